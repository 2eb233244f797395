#!/usr/bin/env python3
"""Soak run with faults (issue 17): training for --minutes while workers, the
server and one worker's link are broken on a schedule. Needs root and iproute2
(network namespaces); run from the repository root after building:

  python3 bench/soak/soak.py [--build build] [--minutes 60] [--out DIR]

Topology (bench/server/netns_multihost.py): namespace "srv" runs e2eaff-server
(preset configs/train_push_drawer.json, listening on 0.0.0.0:PORT) with one
spawned worker (local-0, supervised by the server); namespace "b" runs one
external worker (hostB-0, restarted by this script), reaching the server over
its veth link; namespace "a" runs bench/soak/query_probe, one
Affordance.Query every --probe-period-ms.

Faults, at times relative to the start (T = --minutes):
  - SIGKILL of a worker every --worker-kill-every-s, alternating local-0 (the
    server's supervisor restarts it) and hostB-0 (restarted here after 5 s);
  - SIGKILL of the server at 0.30 T and 0.62 T (--server-kills 2, the
    default; with N others at (i + 1) / (N + 1) T, and none with 0, so that
    one server process lives the whole run and its RSS is watched for
    hours); it is restarted on the same run directory 3 s later and resumes
    from its newest valid checkpoint;
  - hostB-0's link cut (`ip link set ... down` on the server side) at 0.15 T
    and 0.80 T for --link-down-s, then restored.
At T the server gets SIGTERM (a final checkpoint, exit 0).

Checks (each printed with its figures; the last line is PASS or FAIL):
  finishes    the last server exits 0 after writing its final checkpoint;
  checkpoints every checkpoint on disk at the end, and the copies taken right
              after each server kill, load whole (`e2eaff-server
              --verify-checkpoint`, the load a resume does);
  resume      per server kill: iterations lost (last completed before the kill
              minus the one resumed from) <= server.checkpoint_every + 1 (the
              iterations since the last checkpoint, plus the one in flight);
              the state the resumed server reports loading (mean training
              success, contact-buffer records: its "resumed from" log line)
              equals that of the checkpoint file, and is printed beside the
              last Status before the kill;
  buffers     the final checkpoint's contact-buffer records >= those before
              the first server kill (nothing lost; the buffers only grow);
  workers     after each worker kill, a worker of that name holds environments
              again within --rejoin-limit-s and training goes on;
  link        after each link restore, hostB-0 holds environments again within
              --rejoin-limit-s;
  rss         per server process that ran >= 10 minutes: the least-squares
              slope of its RSS after its first 3 minutes, times one hour, is
              under --rss-growth-limit of its mean (flat), or, where it is
              not, what the allocator holds (heap in use + free, from
              metrics.jsonl) is flat: RSS then grows only by first touches
              of pages the heap already has; curve in rss.csv;
  heap        the same for the heap in use (glibc's count of allocated,
              unfreed bytes, from metrics.jsonl's heap_in_use_mb): a leak
              grows it, while memory the allocator keeps after frees (RSS
              above it) does not; curve in heap.csv;
  queries     no failed query while a server was up (from its first answered
              query to its kill), p50 / p99 latency of those queries printed.
Everything goes to --out (default /tmp/e2eaff-soak): server-<n>.log,
worker logs, probe.txt, rss.csv, heap.csv, status.jsonl, events.jsonl, summary.json.
"""
import argparse
import glob
import importlib.util
import json
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
PORT = 50071
SERVER_IP = "10.231.0.1"


def load_netns_multihost():
    """bench/server/netns_multihost.py: its Topology and read_metrics."""
    spec = importlib.util.spec_from_file_location(
        "netns_multihost", os.path.join(ROOT, "bench", "server", "netns_multihost.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


NETNS = load_netns_multihost()


def server_kill_fractions(n):
    """When the server is killed, as fractions of the run: the documented
    0.30 and 0.62 for two kills, evenly spaced otherwise."""
    if n < 0:
        raise SystemExit("--server-kills must be >= 0, got %d" % n)
    if n == 2:
        return (0.30, 0.62)
    return tuple((i + 1) / (n + 1) for i in range(n))


def rss_slope_mb_per_hour(pts):
    """Least-squares slope of (t_s, rss_mb) points, in MB per hour."""
    n = len(pts)
    mt = sum(t for t, _ in pts) / n
    mr = sum(r for _, r in pts) / n
    return 3600 * sum((t - mt) * (r - mr) for t, r in pts) / max(1e-9, sum((t - mt) ** 2 for t, _ in pts))


def memory_trend(pts):
    """(mean, slope, second-half slope) of (t_s, mb) points; slopes in MB per hour.
    The second half alone matters because the allocator's warm-up is over by
    then, so growth that remains there is the leak signature."""
    n = len(pts)
    late = pts[n // 2:]
    return (sum(v for _, v in pts) / n, rss_slope_mb_per_hour(pts),
            rss_slope_mb_per_hour(late) if len(late) >= 2 else float("nan"))


class Soak:
    def __init__(self, args, topo):
        self.args, self.topo = args, topo
        self.out = args.out
        self.run_dir = os.path.join(self.out, "run")
        self.t0 = time.time()
        self.events = open(os.path.join(self.out, "events.jsonl"), "w")
        self.status_log = open(os.path.join(self.out, "status.jsonl"), "w")
        self.rss_log = open(os.path.join(self.out, "rss.csv"), "w")
        self.rss_log.write("t_s,server_incarnation,server_rss_mb,workers_rss_mb\n")
        self.server = None
        self.server_n = 0
        self.server_started = []  # (incarnation, t_s)
        self.worker_b = None
        self.probe = None
        self.failures = []
        self.next_sample = 0.0
        self.last_status_before_kill = None

    # ---- bookkeeping
    def now(self):
        return time.time() - self.t0

    def event(self, kind, **kw):
        row = dict(t_s=round(self.now(), 2), event=kind, **kw)
        self.events.write(json.dumps(row) + "\n")
        self.events.flush()
        print("[soak %7.1f s] %s %s" % (row["t_s"], kind, json.dumps(kw)), flush=True)

    def fail(self, what):
        self.failures.append(what)
        self.event("check_failed", what=what)

    # ---- processes
    def server_cmd(self):
        a = self.args
        cmd = self.topo.exec_prefix("srv") + [
            os.path.join(a.build, "server/e2eaff-server"), "--config", os.path.join(ROOT, "configs/train_push_drawer.json"),
            "--run-dir", self.run_dir, "--listen", "0.0.0.0:%d" % PORT, "--spawn-workers", "1",
            "--set", "catalogue.dir=" + a.catalogue, "--set", "server.checkpoint_every=%d" % a.checkpoint_every,
            "--set", "server.keep_checkpoints=3", "--set", "server.worker_timeout_s=%g" % a.worker_timeout_s,
            "--set", "server.time_budget_s=0", "--set", "server.max_iterations=0"]
        return cmd

    def start_server(self):
        self.server_n += 1
        log = open(os.path.join(self.out, "server-%d.log" % self.server_n), "w")
        self.server = subprocess.Popen(self.server_cmd(), stdout=log, stderr=subprocess.STDOUT,
                                       start_new_session=True, cwd=ROOT)
        self.server_started.append((self.server_n, self.now()))
        self.event("server_started", incarnation=self.server_n, pid=self.server.pid)

    def server_log(self, n=None):
        try:
            with open(os.path.join(self.out, "server-%d.log" % (n or self.server_n))) as f:
                return f.read()
        except FileNotFoundError:
            return ""

    def start_worker_b(self):
        a = self.args
        log = open(os.path.join(self.out, "hostB-0.log"), "a")
        self.worker_b = subprocess.Popen(self.topo.exec_prefix("b") + [
            os.path.join(a.build, "sim_worker/sim_worker"), "--server", "%s:%d" % (SERVER_IP, PORT),
            "--name", "hostB-0", "--max-envs", "32", "--cache-dir", os.path.join(self.out, "cache-hostB")],
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True, cwd=ROOT)
        self.event("worker_started", name="hostB-0", pid=self.worker_b.pid)

    def start_probe(self):
        a = self.args
        self.probe_out = open(os.path.join(self.out, "probe.txt"), "w")
        self.probe = subprocess.Popen(self.topo.exec_prefix("a") + [
            os.path.join(a.build, "bench/soak/query_probe"), "--server", "%s:%d" % (SERVER_IP, PORT),
            "--period-ms", str(a.probe_period_ms), "--deadline-ms", "5000"],
            stdout=self.probe_out, stderr=subprocess.DEVNULL, start_new_session=True, cwd=ROOT)

    def local_worker_pids(self):
        """The current server's spawned workers (their --parent-pid is the
        server's pid; other runs' local-0 workers are left alone)."""
        if self.server is None:
            return []
        parent = str(self.server.pid).encode()
        pids = []
        for d in glob.glob("/proc/[0-9]*"):
            try:
                with open(d + "/cmdline", "rb") as f:
                    argv = f.read().split(b"\0")
            except OSError:
                continue
            if (argv and argv[0].endswith(b"sim_worker") and b"local-0" in argv and b"--parent-pid" in argv and
                    argv[argv.index(b"--parent-pid") + 1:argv.index(b"--parent-pid") + 2] == [parent]):
                pids.append(int(os.path.basename(d)))
        return pids

    # ---- observation
    def status(self):
        r = subprocess.run(self.topo.exec_prefix("srv") + [
            os.path.join(self.args.build, "cli/e2eaffctl"), "status", "--json", "--server", "127.0.0.1:%d" % PORT,
            "--timeout", "3"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
        if r.returncode != 0:
            return None
        try:
            return json.loads(r.stdout)
        except ValueError:
            return None

    def record_status(self):
        s = self.status()
        if s is not None:
            s["t_s"] = round(self.now(), 2)
            s["incarnation"] = self.server_n
            self.status_log.write(json.dumps(s) + "\n")
            self.status_log.flush()
        return s

    def rss_mb(self, pid):
        try:
            with open("/proc/%d/status" % pid) as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        return int(line.split()[1]) / 1024.0
        except OSError:
            pass
        return None

    def record_rss(self):
        srv = self.rss_mb(self.server.pid) if self.server and self.server.poll() is None else None
        workers = [self.rss_mb(p) for p in self.local_worker_pids()]
        if self.worker_b and self.worker_b.poll() is None:
            workers.append(self.rss_mb(self.worker_b.pid))
        w = sum(x for x in workers if x)
        self.rss_log.write("%.1f,%d,%s,%.1f\n" % (self.now(), self.server_n, "%.1f" % srv if srv else "", w))
        self.rss_log.flush()

    def metrics_rows(self):
        return NETNS.read_metrics(self.run_dir)

    def last_iteration(self):
        rows = self.metrics_rows()
        return max((r.get("iteration", 0) for r in rows), default=0)

    def holds(self, name_prefix):
        s = self.status()
        if not s:
            return False
        # Holding environments and heard from in the last 3 s: a worker cut
        # off keeps its slots until server.worker_timeout_s, silent.
        return any(w.get("name", "").startswith(name_prefix) and w.get("slots", 0) > 0 and
                   w.get("seconds_since_heard", 1e9) < 3 for w in s.get("workers", []))

    def verify(self, path):
        r = subprocess.run([os.path.join(self.args.build, "server/e2eaff-server"), "--verify-checkpoint", path,
                            "--config", os.path.join(self.run_dir, "config.json")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        if r.returncode != 0:
            return None, r.stderr.strip().splitlines()[-1:] or ["exit %d" % r.returncode]
        return json.loads(r.stdout.strip().splitlines()[-1]), None

    # ---- waiting while sampling
    def sleep_until(self, t_s, until=None):
        """Sleeps until t_s (soak time), sampling RSS and status; stops early
        when `until()` holds. Returns True when until() held."""
        while self.now() < t_s:
            if until is not None and until():
                return True
            if self.now() >= self.next_sample:
                self.next_sample = self.now() + self.args.sample_every_s
                self.record_rss()
                self.record_status()
            time.sleep(1.0)
        return until() if until is not None else False

    def wait_for(self, pred, limit_s):
        end = self.now() + limit_s
        return self.sleep_until(end, pred)

    # ---- faults
    def kill_worker(self, k):
        it_before = self.last_iteration()
        if k % 2 == 0:
            pids = self.local_worker_pids()
            if not pids:
                self.fail("worker kill %d: no local-0 process to kill" % k)
                return
            for p in pids:
                os.kill(p, signal.SIGKILL)
            self.event("worker_killed", name="local-0", pids=pids)
            name = "local-"
        else:
            os.killpg(self.worker_b.pid, signal.SIGKILL)
            self.worker_b.wait()
            self.event("worker_killed", name="hostB-0", pid=self.worker_b.pid)
            time.sleep(5)
            self.start_worker_b()
            name = "hostB-"
        t = self.now()
        if self.wait_for(lambda: self.holds(name) and self.last_iteration() > it_before, self.args.rejoin_limit_s):
            self.event("worker_rejoined", name=name, seconds=round(self.now() - t, 1),
                       iteration=self.last_iteration())
        else:
            self.fail("worker kill %d (%s): no rejoin and new iteration within %d s" % (k, name, self.args.rejoin_limit_s))

    def cut_link(self, k):
        self.topo.link("b", False)
        self.event("link_down", host="b")
        self.sleep_until(self.now() + self.args.link_down_s)
        self.topo.link("b", True)
        t = self.now()
        self.event("link_up", host="b")
        if self.wait_for(lambda: self.holds("hostB-"), self.args.rejoin_limit_s):
            self.event("link_rejoined", seconds=round(self.now() - t, 1))
        else:
            self.fail("link cut %d: hostB-0 holds no environments %d s after the link came back" %
                      (k, self.args.rejoin_limit_s))

    def kill_server(self, k):
        self.last_status_before_kill = self.record_status()
        it_before = self.last_iteration()
        os.kill(self.server.pid, signal.SIGKILL)
        self.server.wait()
        self.event("server_killed", incarnation=self.server_n, last_iteration=it_before)
        self.down_windows.append([self.now(), None])
        kept = os.path.join(self.out, "kept", "kill-%d" % k)
        shutil.copytree(os.path.join(self.run_dir, "checkpoints"), kept)
        time.sleep(3)
        self.start_server()
        marker = "[server] resumed from "
        if not self.wait_for(lambda: marker in self.server_log(), 120):
            self.fail("server kill %d: the restarted server did not resume (server-%d.log)" % (k, self.server_n))
            return
        # "[server] resumed from P (iteration N, E env steps, mean training
        # success S, R contact-buffer records)": the state the new server holds.
        line = [l for l in self.server_log().splitlines() if marker in l][0]
        path = line[len(marker):].split(" (iteration")[0]
        fields = line.split("(iteration ")[1].rstrip(")").split(", ")
        resumed = int(fields[0])
        loaded = dict(mean_success=float(fields[2].split()[-1]), buffer_records=int(fields[3].split()[0]))
        lost = it_before - resumed
        self.event("server_resumed", incarnation=self.server_n, checkpoint=path, resumed_iteration=resumed,
                   iterations_lost=lost, **loaded)
        self.kills.append(dict(kill=k, last_iteration=it_before, resumed_iteration=resumed, lost=lost,
                               checkpoint=os.path.join(kept, os.path.basename(path)), loaded=loaded,
                               status_before=self.last_status_before_kill))
        if lost > self.args.checkpoint_every + 1:
            self.fail("server kill %d: %d iterations lost (> checkpoint_every %d + 1 in flight)" %
                      (k, lost, self.args.checkpoint_every))

    # ---- the run
    def run(self):
        a = self.args
        T = a.minutes * 60.0
        self.down_windows = []
        self.kills = []
        plan = []
        t = a.worker_kill_every_s
        k = 0
        while t < T - 60:
            plan.append((t, "worker", k))
            k += 1
            t += a.worker_kill_every_s
        for i, f in enumerate(server_kill_fractions(a.server_kills)):
            plan.append((f * T, "server", i))
        for i, f in enumerate((0.15, 0.80)):
            plan.append((f * T, "link", i))
        plan.sort()
        self.event("plan", minutes=a.minutes, faults=[(round(t), kind) for t, kind, _ in plan])
        self.start_server()
        self.start_worker_b()
        self.start_probe()
        if not self.wait_for(lambda: self.last_iteration() >= 1, 300):
            self.fail("no iteration completed in the first 300 s (server-1.log)")
            return
        self.event("training", iteration=self.last_iteration())
        for t, kind, i in plan:
            self.sleep_until(t)
            if self.server.poll() is not None:
                self.fail("server exited by itself with code %s (server-%d.log)" % (self.server.returncode, self.server_n))
                return
            {"worker": self.kill_worker, "server": self.kill_server, "link": self.cut_link}[kind](i)
        self.sleep_until(T)
        self.final_iteration_before_stop = self.last_iteration()
        self.stop_sent_t = self.now()
        self.server.send_signal(signal.SIGTERM)
        try:
            rc = self.server.wait(timeout=180)
        except subprocess.TimeoutExpired:
            rc = None
            os.kill(self.server.pid, signal.SIGKILL)
        self.event("server_stopped", code=rc)
        if rc != 0 or "[server] checkpoint " not in self.server_log():
            self.fail("finishes: the last server exited with %s without its final checkpoint" % rc)
        self.end_t = self.now()

    def stop_all(self):
        for p in (self.probe, self.worker_b, self.server):
            if p is not None and p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                    p.wait(timeout=30)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    try:
                        os.killpg(p.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass

    # ---- checks after the run
    def check(self):
        summary = {"minutes": self.args.minutes, "server_incarnations": self.server_n,
                   "final_iteration": self.last_iteration(), "kills": []}
        # checkpoints
        paths = sorted(glob.glob(os.path.join(self.run_dir, "checkpoints", "*.e2ck")))
        paths += sorted(glob.glob(os.path.join(self.out, "kept", "*", "*.e2ck")))
        loaded, states = 0, {}
        for p in paths:
            st, why = self.verify(p)
            if st is None:
                self.fail("checkpoints: %s does not load: %s" % (p, why))
            else:
                loaded += 1
                states[p] = st
        summary["checkpoints_verified"] = "%d of %d" % (loaded, len(paths))
        print("checkpoints  %d of %d load whole" % (loaded, len(paths)))
        # resume
        for k in self.kills:
            ck = states.get(k["checkpoint"])
            before = k.pop("status_before") or {}
            if ck is None:
                self.fail("resume: kill %d: the checkpoint resumed from was not kept (%s)" % (k["kill"], k["checkpoint"]))
                continue
            k["checkpoint_buffer_records"] = sum(o["buffer_fill"] for o in ck["objects"])
            k["checkpoint_mean_success"] = statistics.mean(o["success_rate"] for o in ck["objects"])
            k["before_kill"] = dict(iteration=before.get("iteration"), mean_success=before.get("mean_success_train"),
                                    buffer_records=sum(o.get("buffer_fill", 0) for o in before.get("objects", [])))
            # The resumed server holds exactly what the file holds ...
            same = (abs(k["loaded"]["mean_success"] - k["checkpoint_mean_success"]) < 2e-6 and
                    k["loaded"]["buffer_records"] == k["checkpoint_buffer_records"])
            k["loaded_equals_checkpoint"] = same
            if not same:
                self.fail("resume: kill %d: the resumed server's state %s differs from its checkpoint's "
                          "(mean success %.6f, %d records)" % (k["kill"], k["loaded"], k["checkpoint_mean_success"],
                                                               k["checkpoint_buffer_records"]))
            summary["kills"].append(k)
            print("resume       kill %d: last iteration %d, resumed %d, lost %d; before the kill: mean success "
                  "%.3f, %d buffer records (iteration %s); resumed with %.3f, %d (== checkpoint: %s)" %
                  (k["kill"], k["last_iteration"], k["resumed_iteration"], k["lost"],
                   k["before_kill"]["mean_success"] or float("nan"), k["before_kill"]["buffer_records"],
                   k["before_kill"]["iteration"], k["loaded"]["mean_success"], k["loaded"]["buffer_records"], same))
        # buffers
        finals = [p for p in paths if "/kept/" not in p]
        if finals and self.kills:
            final = states.get(finals[-1])
            before = self.kills[0].get("checkpoint_buffer_records")
            if final is not None and before is not None:
                after = sum(o["buffer_fill"] for o in final["objects"])
                summary["buffer_records_first_kill_final"] = [before, after]
                print("buffers      %d records at the first kill's checkpoint, %d in the final one" % (before, after))
                if after < before:
                    self.fail("buffers: %d records at the end < %d before the first kill" % (after, before))
        # rss
        rows = []
        with open(os.path.join(self.out, "rss.csv")) as f:
            next(f)
            for line in f:
                t, inc, srv, _w = line.strip().split(",")
                if srv:
                    rows.append((float(t), int(inc), float(srv)))
        starts = dict(self.server_started)
        summary["rss"] = []
        rss_growing = {}  # incarnation -> failure text, decided after the heap figures
        for inc in sorted(starts):
            pts = [(t, r) for t, i, r in rows if i == inc and t - starts[inc] >= 180]
            if len(pts) < 2 or pts[-1][0] - starts[inc] < 600:
                continue
            n = len(pts)
            mr, per_hour, late_per_hour = memory_trend(pts)
            summary["rss"].append(dict(incarnation=inc, mean_mb=round(mr, 1), slope_mb_per_hour=round(per_hour, 2),
                                       second_half_slope_mb_per_hour=round(late_per_hour, 2),
                                       minutes=round((pts[-1][0] - starts[inc]) / 60, 1),
                                       first_mb=pts[0][1], last_mb=pts[-1][1], samples=n))
            print("rss          server %d: mean %.0f MB, %.0f -> %.0f MB, slope %+.1f MB/hour "
                  "(second half %+.1f; %d samples over %.0f min)" %
                  (inc, mr, pts[0][1], pts[-1][1], per_hour, late_per_hour, n, (pts[-1][0] - starts[inc]) / 60))
            if abs(per_hour) > self.args.rss_growth_limit * mr:
                rss_growing[inc] = "rss: server %d grows %.1f MB/hour (> %.0f %% of its mean %.0f MB)" % (
                    inc, per_hour, 100 * self.args.rss_growth_limit, mr)
        # heap in use, from the server's own per-iteration rows
        summary["heap"] = []
        order = sorted(starts)
        heap_rows = [(float(r["time"]) - self.t0, float(r["heap_in_use_mb"]), float(r.get("heap_free_mb", -1)),
                      float(r.get("rss_mb", -1)))
                     for r in self.metrics_rows() if r.get("heap_in_use_mb", -1) >= 0 and "time" in r]
        with open(os.path.join(self.out, "heap.csv"), "w") as f:
            f.write("t_s,heap_in_use_mb,heap_free_mb,rss_mb\n")
            for t, u, fr, rs in heap_rows:
                f.write("%.1f,%.1f,%.1f,%.1f\n" % (t, u, fr, rs))
        footprint_flat = {}
        for k, inc in enumerate(order):
            end = starts[order[k + 1]] if k + 1 < len(order) else float("inf")
            pts = [(t, u) for t, u, _, _ in heap_rows if starts[inc] + 180 <= t < end]
            # What the allocator holds (in use + free): RSS can grow inside it as
            # pages it already has are touched for the first time, a leak cannot.
            held = [(t, u + fr) for t, u, fr, _ in heap_rows if starts[inc] + 180 <= t < end and fr >= 0]
            if len(held) >= 2:
                mh = sum(h for _, h in held) / len(held)
                held_per_hour = rss_slope_mb_per_hour(held)
                footprint_flat[inc] = abs(held_per_hour) <= self.args.rss_growth_limit * mh
                print("heap held    server %d: in use + free mean %.0f MB, slope %+.2f MB/hour" %
                      (inc, mh, held_per_hour))
            if len(pts) < 2 or pts[-1][0] - starts[inc] < 600:
                continue
            n = len(pts)
            mu, per_hour, late_per_hour = memory_trend(pts)
            summary["heap"].append(dict(incarnation=inc, mean_in_use_mb=round(mu, 1), slope_mb_per_hour=round(per_hour, 2),
                                        second_half_slope_mb_per_hour=round(late_per_hour, 2),
                                        first_mb=pts[0][1], last_mb=pts[-1][1], samples=n))
            print("heap         server %d: in use mean %.0f MB, %.1f -> %.1f MB, slope %+.2f MB/hour "
                  "(second half %+.2f; %d iterations)" % (inc, mu, pts[0][1], pts[-1][1], per_hour, late_per_hour, n))
            if abs(per_hour) > self.args.rss_growth_limit * mu:
                self.fail("heap: server %d's heap in use grows %.1f MB/hour (> %.0f %% of its mean %.0f MB)" %
                          (inc, per_hour, 100 * self.args.rss_growth_limit, mu))
        for inc, what in sorted(rss_growing.items()):
            if footprint_flat.get(inc):
                print("rss          server %d: the growth is within a constant allocator footprint (first touches "
                      "of memory it already holds), not a leak" % inc)
                summary.setdefault("rss_growth_within_heap", []).append(inc)
            else:
                self.fail(what)
        # queries
        calls = []
        with open(os.path.join(self.out, "probe.txt")) as f:
            for line in f:
                parts = line.split()
                if len(parts) == 3:
                    calls.append((float(parts[0]) - self.t0, float(parts[1]), int(parts[2])))
        # A server is "up" from its first answered query to its kill (or the final SIGTERM).
        ends = [w[0] for w in self.down_windows] + [getattr(self, "stop_sent_t", self.end_t)]
        up_lat, up_fail, down_calls = [], [], 0
        begin = 0.0
        for inc, end in zip(sorted(starts), ends):
            start = starts[inc]
            first_ok = next((t for t, _, c in calls if t >= start and t < end and c == 0), None)
            for t, ms, c in calls:
                if start <= t < end and first_ok is not None and t >= first_ok:
                    (up_lat.append(ms) if c == 0 else up_fail.append((round(t, 1), c)))
                elif begin <= t < end:
                    down_calls += 1
            begin = end
        up_lat.sort()

        def pct(q):
            return up_lat[min(len(up_lat) - 1, int(q * (len(up_lat) - 1) + 0.5))] if up_lat else float("nan")
        summary["queries"] = dict(answered=len(up_lat), failed_while_up=len(up_fail), calls_while_down=down_calls,
                                  p50_ms=pct(0.5), p99_ms=pct(0.99), max_ms=up_lat[-1] if up_lat else None)
        print("queries      %d answered while up, %d failed while up, %d made while a server was down; "
              "p50 %.1f ms, p99 %.1f ms, max %.1f ms" % (len(up_lat), len(up_fail), down_calls, pct(0.5), pct(0.99),
                                                         up_lat[-1] if up_lat else float("nan")))
        if up_fail:
            self.fail("queries: %d failed while a server was up (first: %s)" % (len(up_fail), up_fail[:5]))
        if not up_lat:
            self.fail("queries: none answered")
        summary["failures"] = self.failures
        with open(os.path.join(self.out, "summary.json"), "w") as f:
            json.dump(summary, f, indent=2)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--build", default=os.path.join(ROOT, "build"))
    p.add_argument("--catalogue", default=os.path.join(ROOT, "runs", "catalogue"))
    p.add_argument("--out", default="/tmp/e2eaff-soak")
    p.add_argument("--minutes", type=float, default=60)
    p.add_argument("--worker-kill-every-s", type=float, default=240)
    p.add_argument("--link-down-s", type=float, default=30)
    p.add_argument("--server-kills", type=int, default=2, help="server SIGKILLs during the run (0: none)")
    p.add_argument("--checkpoint-every", type=int, default=10)
    p.add_argument("--worker-timeout-s", type=float, default=10)
    p.add_argument("--rejoin-limit-s", type=int, default=120)
    p.add_argument("--probe-period-ms", type=int, default=500)
    p.add_argument("--sample-every-s", type=int, default=10)
    p.add_argument("--rss-growth-limit", type=float, default=0.10, help="of the mean RSS, per hour")
    args = p.parse_args()
    args.build = os.path.abspath(args.build)
    args.catalogue = os.path.abspath(args.catalogue)
    if os.geteuid() != 0 or shutil.which("ip") is None:
        print("soak: needs root and iproute2 (network namespaces)\nFAIL")
        sys.exit(1)
    for exe in ("server/e2eaff-server", "sim_worker/sim_worker", "cli/e2eaffctl", "bench/soak/query_probe"):
        if not os.path.exists(os.path.join(args.build, exe)):
            print("soak: %s is not built (bash scripts/build.sh)\nFAIL" % os.path.join(args.build, exe))
            sys.exit(1)
    if os.path.exists(args.out):
        shutil.rmtree(args.out)
    os.makedirs(args.out)
    if not os.path.exists(os.path.join(args.catalogue, "catalogue.json")):
        subprocess.run([os.path.join(args.build, "cli/e2eaffctl"), "dataset", "generate", "--out", args.catalogue],
                       check=True)
    topo = NETNS.Topology("e2eaff-soak-%d" % os.getpid())
    soak = Soak(args, topo)
    try:
        topo.create()
        soak.run()
    except Exception as e:  # a broken harness is a failed soak, with the reason
        soak.fail("harness: %r" % e)
    finally:
        soak.stop_all()
        topo.destroy()
    if not hasattr(soak, "end_t"):
        soak.end_t = soak.now()
    try:
        soak.check()
    except Exception as e:
        soak.fail("checks: %r" % e)
    for f in soak.failures:
        print("failed: " + f)
    print("PASS" if not soak.failures else "FAIL")
    sys.exit(0 if not soak.failures else 1)


if __name__ == "__main__":
    main()
