#!/usr/bin/env python3
"""Multi-host figures in network namespaces (needs root and iproute2).

The topology of tests/integration/multihost_test.cc: namespace "srv" holds
e2eaff-server (TLS + token, listening on 10.231.0.1), namespaces "a" and "b"
are two worker hosts, each with one veth link to "srv". Prints

  one_host   env steps/s with 2 workers on host a;
  two_hosts  env steps/s with 1 worker on host a and 1 on host b;
  recovery   host b's link is cut for --down-s seconds and restored, --cycles
             times; per cycle the seconds from `link up` until b's worker
             holds environments again and until the first iteration that
             contains its steps has completed.

Throughput is the median of metrics.jsonl's env_steps_per_s over iterations
4 onward of a --seconds run. Run from the repository root after building:

  python3 bench/server/netns_multihost.py [--build build] [--seconds 60]

The preset is configs/train_push_drawer.json (32 envs, small networks) with
the catalogue in runs/catalogue (generated when missing); the recovery runs
also set server.worker_timeout_s (--worker-timeout-s, 5). Everything it
creates is under --out (default /tmp/e2eaff-netns-bench) and in namespaces
named e2eaff-bench-<pid>-*, removed at the end.
"""
import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time

SERVER_IP = "10.231.0.1"
PORT = 50051


def sh(args, check=True, capture=True):
    r = subprocess.run(args, stdout=subprocess.PIPE if capture else None,
                       stderr=subprocess.STDOUT if capture else None, text=True)
    if check and r.returncode != 0:
        raise RuntimeError("`%s` failed: %s" % (" ".join(args), r.stdout))
    return r


def read_metrics(run_dir):
    """RUN_DIR/metrics.jsonl's rows; a line being written (not yet JSON) is
    skipped, a missing file gives none."""
    rows = []
    try:
        with open(os.path.join(run_dir, "metrics.jsonl")) as f:
            for line in f:
                try:
                    rows.append(json.loads(line))
                except ValueError:
                    pass
    except FileNotFoundError:
        pass
    return rows


class Topology:
    def __init__(self, base):
        self.base = base
        self.ns = {"srv": base + "-srv", "a": base + "-a", "b": base + "-b"}

    def create(self):
        srv, a, b = self.ns["srv"], self.ns["a"], self.ns["b"]
        steps = [
            ["netns", "add", srv], ["netns", "add", a], ["netns", "add", b],
            ["-n", srv, "link", "set", "lo", "up"], ["-n", a, "link", "set", "lo", "up"],
            ["-n", b, "link", "set", "lo", "up"],
            ["link", "add", "to-a", "netns", srv, "type", "veth", "peer", "name", "uplink", "netns", a],
            ["link", "add", "to-b", "netns", srv, "type", "veth", "peer", "name", "uplink", "netns", b],
            ["-n", srv, "addr", "add", SERVER_IP + "/32", "dev", "lo"],
            ["-n", srv, "addr", "add", "10.231.1.1/24", "dev", "to-a"],
            ["-n", srv, "addr", "add", "10.231.2.1/24", "dev", "to-b"],
            ["-n", a, "addr", "add", "10.231.1.2/24", "dev", "uplink"],
            ["-n", b, "addr", "add", "10.231.2.2/24", "dev", "uplink"],
            ["-n", srv, "link", "set", "to-a", "up"], ["-n", srv, "link", "set", "to-b", "up"],
            ["-n", a, "link", "set", "uplink", "up"], ["-n", b, "link", "set", "uplink", "up"],
            ["-n", a, "route", "add", "default", "via", "10.231.1.1", "dev", "uplink"],
            ["-n", b, "route", "add", "default", "via", "10.231.2.1", "dev", "uplink"],
        ]
        for s in steps:
            sh(["ip"] + s)

    def destroy(self):
        for ns in self.ns.values():
            pids = sh(["ip", "netns", "pids", ns], check=False).stdout.split()
            for p in pids:
                if p.isdigit() and int(p) > 1:
                    try:
                        os.kill(int(p), signal.SIGKILL)
                    except ProcessLookupError:
                        pass
            sh(["ip", "netns", "del", ns], check=False)

    def exec_prefix(self, host):
        return ["ip", "netns", "exec", self.ns[host]]

    def link(self, host, up):
        sh(["ip", "-n", self.ns["srv"], "link", "set", "to-" + host, "up" if up else "down"])


class Run:
    """One server and its workers in the topology, with a fresh run directory."""

    def __init__(self, args, topo, name, overrides):
        self.args, self.topo = args, topo
        self.dir = os.path.join(args.out, name)
        subprocess.run(["rm", "-rf", self.dir], check=True)
        os.makedirs(self.dir)
        self.procs = []
        addr = "%s:%d" % (SERVER_IP, PORT)
        self.addr = addr
        cmd = topo.exec_prefix("srv") + [
            os.path.join(args.build, "server/e2eaff-server"), "--config", "configs/train_push_drawer.json",
            "--set", "catalogue.dir=" + args.catalogue, "--run-dir", self.dir, "--listen", addr,
            "--token-file", args.token, "--tls-cert", args.cert, "--tls-key", args.key]
        for o in overrides:
            cmd += ["--set", o]
        self.server = self._spawn(cmd, "server.log")

    def _spawn(self, cmd, log):
        f = open(os.path.join(self.dir, log), "w")
        p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(p)
        return p

    def worker(self, host, name):
        cmd = self.topo.exec_prefix(host) + [
            os.path.join(self.args.build, "sim_worker/sim_worker"), "--server", self.addr, "--tls-ca",
            self.args.cert, "--token-file", self.args.token, "--name", name, "--max-envs", "32",
            "--cache-dir", os.path.join(self.dir, "cache-" + name)]
        return self._spawn(cmd, name + ".log")

    def status(self):
        r = subprocess.run(self.topo.exec_prefix("srv") + [
            os.path.join(self.args.build, "cli/e2eaffctl"), "status", "--json", "--server", self.addr,
            "--tls-ca", self.args.cert, "--token-file", self.args.token, "--timeout", "3"],
            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        if r.returncode != 0:
            return None
        return json.loads(r.stdout)

    def metrics(self):
        return read_metrics(self.dir)

    def stop(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def slots(status, prefix):
    """Slots held by workers named prefix*; None when none is listed."""
    ws = [w for w in status.get("workers", []) if w.get("name", "").startswith(prefix)]
    return sum(w.get("slots", 0) for w in ws) if ws else None


def throughput(args, topo, name, placement):
    run = Run(args, topo, name, ["server.time_budget_s=%d" % args.seconds])
    try:
        for host, wname in placement:
            run.worker(host, wname)
        run.server.wait(timeout=args.seconds + 300)
    finally:
        run.stop()
    rows = [r for r in run.metrics() if r.get("iteration", 0) >= 4]
    rates = [r["env_steps_per_s"] for r in rows if r.get("env_steps_per_s", 0) > 0]  # skip step-less windows
    if not rates:
        raise RuntimeError("%s: no iterations; see %s/server.log" % (name, run.dir))
    return {"iterations": len(run.metrics()), "median_env_steps_per_s": statistics.median(rates),
            "workers_median": statistics.median(r.get("workers", 0) for r in rows)}


def wait(pred, timeout, period=0.1):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(period)
    return None


def recovery(args, topo):
    run = Run(args, topo, "recovery", ["server.time_budget_s=3600",
                                       "server.worker_timeout_s=%g" % args.worker_timeout_s])
    cycles = []
    try:
        run.worker("a", "hostA-0")
        run.worker("b", "hostB-0")

        def both():
            s = run.status()
            return s if s and (slots(s, "hostA-") or 0) > 0 and (slots(s, "hostB-") or 0) > 0 else None

        for c in range(args.cycles):
            s = wait(both, 180)
            if not s:
                raise RuntimeError("workers on both hosts never held environments; see " + run.dir)
            it = s["iteration"]
            if not wait(lambda: (run.status() or {}).get("iteration", 0) >= it + 5, 180):
                raise RuntimeError("training stalled before cycle %d" % c)
            topo.link("b", False)
            t_down = time.monotonic()
            dropped = wait(lambda: (lambda s: s is not None and slots(s, "hostB-") is None)(run.status()), 120)
            t_dropped = time.monotonic() - t_down if dropped else float("nan")
            time.sleep(max(0.0, args.down_s - (time.monotonic() - t_down)))
            topo.link("b", True)
            t_up = time.monotonic()
            s = wait(lambda: (lambda s: s if s and (slots(s, "hostB-") or 0) > 0 else None)(run.status()), 120)
            if not s:
                raise RuntimeError("host b's worker did not re-join; see " + run.dir)
            t_assigned = time.monotonic() - t_up
            # The iteration in progress when b got its environments may not
            # record them; the one after it does.
            it_assigned = s["iteration"]
            s2 = wait(lambda: (lambda s: s if s and s["iteration"] >= it_assigned + 1 and
                               (slots(s, "hostB-") or 0) > 0 else None)(run.status()), 120)
            t_iter = time.monotonic() - t_up if s2 else float("nan")
            cycles.append({"dropped_after_s": round(t_dropped, 2), "assigned_after_up_s": round(t_assigned, 2),
                           "iteration_with_b_after_up_s": round(t_iter, 2)})
            print("recovery cycle %d: %s" % (c + 1, json.dumps(cycles[-1])), flush=True)
    finally:
        run.stop()
    return cycles


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--catalogue", default="runs/catalogue")
    ap.add_argument("--out", default="/tmp/e2eaff-netns-bench")
    ap.add_argument("--seconds", type=int, default=60, help="length of each throughput run")
    ap.add_argument("--cycles", type=int, default=3, help="link cut / restore cycles")
    ap.add_argument("--down-s", type=float, default=15, help="seconds each cut lasts")
    ap.add_argument("--worker-timeout-s", type=float, default=5)
    ap.add_argument("--only", choices=["one_host", "two_hosts", "recovery"], action="append",
                    help="run only these parts, in the order given (default: all three)")
    args = ap.parse_args()
    if os.geteuid() != 0:
        sys.exit("netns_multihost: needs root (ip netns add)")
    args.build = os.path.abspath(args.build)
    args.catalogue = os.path.abspath(args.catalogue)
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if "OPENBLAS_CORETYPE" not in os.environ:  # as scripts/train.sh
        flags = open("/proc/cpuinfo").read()
        if " avx512f" in flags:
            os.environ["OPENBLAS_CORETYPE"] = "SkylakeX"
        elif " avx2" in flags:
            os.environ["OPENBLAS_CORETYPE"] = "Haswell"
    if not os.path.exists(os.path.join(args.catalogue, "catalogue.json")):
        sh([os.path.join(args.build, "cli/e2eaffctl"), "dataset", "generate", "--out", args.catalogue])
    args.cert, args.key = os.path.join(args.out, "server.crt"), os.path.join(args.out, "server.key")
    args.token = os.path.join(args.out, "token")
    with open(args.token, "w") as f:
        f.write(os.urandom(16).hex() + "\n")
    sh(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=e2eaff-server",
        "-addext", "subjectAltName=IP:" + SERVER_IP, "-keyout", args.key, "-out", args.cert])
    topo = Topology("e2eaff-bench-%d" % os.getpid())
    only = args.only or ["one_host", "two_hosts", "recovery"]
    results = {}
    try:
        topo.create()
        placements = {"one_host": [("a", "hostA-0"), ("a", "hostA-1")],
                      "two_hosts": [("a", "hostA-0"), ("b", "hostB-0")]}
        for what in only:  # in the order given
            if what == "recovery":
                results["recovery"] = recovery(args, topo)
            else:
                results[what] = throughput(args, topo, what, placements[what])
                print(what + ":", json.dumps(results[what]), flush=True)
    finally:
        topo.destroy()
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
