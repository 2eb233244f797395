#!/usr/bin/env python3
"""Checks a `kubectl kustomize` rendering of deploy/k8s against what e2eaff
needs from it (deploy/README.md).

Contract: reads the multi-document YAML rendering from --render (or stdin) and
prints one line per failed check, naming the object and field; exit status 0
when every check passes, 1 when one fails, 2 on unusable input. Checks are on
the rendered objects only (no cluster): the learner is a StatefulSet of one
with a volumeClaimTemplate mounted at its --run-dir, listens on 0.0.0.0 on the
port its Service and probes use, reads its config from a generated ConfigMap
and its token from a Secret; workers are a Deployment of --workers replicas
whose --server comes from a ConfigMap key naming that Service and whose
--token-file is the same Secret key; both are non-root with a read-only root
file system and no capabilities.

--self-test renders nothing itself: it takes a rendering that passes and
checks that a set of deliberate breakages of it each fail.
"""

import argparse
import copy
import json
import re
import sys

try:
    import yaml
except ImportError:  # pragma: no cover - reported to the caller
    print("check_k8s: python3 module 'yaml' missing (Debian: python3-yaml)",
          file=sys.stderr)
    sys.exit(2)

SERVER = "e2eaff-server"
WORKER = "e2eaff-worker"


class Checker:
    def __init__(self, docs, args):
        self.docs = docs
        self.args = args
        self.errors = []

    # ---- helpers -------------------------------------------------------
    def fail(self, where, msg):
        self.errors.append(f"{where}: {msg}")

    def find(self, kind, name):
        hits = [d for d in self.docs
                if d.get("kind") == kind and d["metadata"].get("name") == name]
        return hits[0] if len(hits) == 1 else None

    def find_prefix(self, kind, prefix):
        """Generated objects carry a content-hash suffix: NAME-<hash>."""
        return [d for d in self.docs if d.get("kind") == kind and
                re.fullmatch(re.escape(prefix) + r"(-[a-z0-9]{10})?",
                             d["metadata"].get("name", ""))]

    @staticmethod
    def arg_value(args, flag):
        """Value of `--flag VALUE` or `--flag=VALUE`; None when absent."""
        for i, a in enumerate(args):
            if a == flag and i + 1 < len(args):
                return args[i + 1]
            if a.startswith(flag + "="):
                return a[len(flag) + 1:]
        return None

    @staticmethod
    def mount_for(container, volumes, path):
        """(volume, relative path) of the volume mount containing path."""
        best = None
        for m in container.get("volumeMounts", []):
            mp = m["mountPath"].rstrip("/")
            if path == mp or path.startswith(mp + "/"):
                if best is None or len(mp) > len(best[0]["mountPath"].rstrip("/")):
                    best = (m, path[len(mp):].lstrip("/"))
        if best is None:
            return None, None
        vol = next((v for v in volumes if v["name"] == best[0]["name"]), None)
        return vol, best[1]

    def secret_key(self, where, container, volumes, path):
        """(secretName, key) a file path reads from, or None (and a failure)."""
        vol, rel = self.mount_for(container, volumes, path)
        if vol is None or "secret" not in vol:
            self.fail(where, f"{path} is not inside a mounted Secret volume")
            return None
        sec = vol["secret"]
        items = sec.get("items")
        key = rel
        if items:
            item = next((i for i in items if i["path"] == rel), None)
            if item is None:
                self.fail(where, f"Secret volume {vol['name']} has no item "
                                 f"with path {rel}")
                return None
            key = item["key"]
        return sec["secretName"], key

    def check_resources(self, where, c):
        res = c.get("resources", {})
        for part in ("requests", "limits"):
            for r in ("cpu", "memory"):
                if r not in res.get(part, {}):
                    self.fail(where, f"resources.{part}.{r} missing")

    def check_security(self, where, pod, c):
        psc = pod.get("securityContext", {})
        csc = c.get("securityContext", {})
        if not (csc.get("runAsNonRoot", psc.get("runAsNonRoot")) is True):
            self.fail(where, "runAsNonRoot is not true")
        uid = csc.get("runAsUser", psc.get("runAsUser"))
        if uid is not None and uid == 0:
            self.fail(where, "runAsUser is 0")
        if csc.get("readOnlyRootFilesystem") is not True:
            self.fail(where, "readOnlyRootFilesystem is not true")
        if csc.get("allowPrivilegeEscalation") is not False:
            self.fail(where, "allowPrivilegeEscalation is not false")
        if "ALL" not in csc.get("capabilities", {}).get("drop", []):
            self.fail(where, "capabilities.drop does not contain ALL")
        if csc.get("capabilities", {}).get("add"):
            self.fail(where, "capabilities.add is not empty")

    def check_namespace(self):
        ns = self.args.namespace
        for d in self.docs:
            got = d["metadata"].get("namespace")
            if ns and got != ns:
                self.fail(f"{d['kind']}/{d['metadata']['name']}",
                          f"namespace is {got!r}, expected {ns!r}")

    # ---- the learner ---------------------------------------------------
    def check_server(self):
        where = f"StatefulSet/{SERVER}"
        sts = self.find("StatefulSet", SERVER)
        if sts is None:
            self.fail(where, "missing (or not unique)")
            return None
        spec = sts["spec"]
        if spec.get("replicas") != 1:
            self.fail(where, f"spec.replicas is {spec.get('replicas')}, must be 1")
        pod = spec["template"]["spec"]
        cs = [c for c in pod["containers"] if c["name"] == "server"]
        if len(cs) != 1:
            self.fail(where, "no container named 'server'")
            return None
        c = cs[0]
        cwhere = f"{where} container server"
        volumes = pod.get("volumes", [])
        cmd = c.get("command", []) + c.get("args", [])
        args = c.get("args", [])
        if not cmd or not cmd[0].endswith("/e2eaff-server"):
            self.fail(cwhere, f"command {c.get('command')} does not run e2eaff-server")

        # --listen 0.0.0.0:PORT and the container port.
        listen = self.arg_value(args, "--listen")
        port = None
        if listen is None:
            self.fail(cwhere, "no --listen (default 127.0.0.1 is unreachable in-cluster)")
        else:
            m = re.fullmatch(r"0\.0\.0\.0:(\d+)", listen)
            if not m:
                self.fail(cwhere, f"--listen {listen} is not 0.0.0.0:PORT")
            else:
                port = int(m.group(1))
        cports = {p["containerPort"]: p.get("name") for p in c.get("ports", [])}
        if port is not None and port not in cports:
            self.fail(cwhere, f"listen port {port} not among containerPorts {sorted(cports)}")

        # Probes: native gRPC (or TCP under TLS) on the listen port.
        for probe in ("readinessProbe", "livenessProbe"):
            p = c.get(probe)
            if p is None:
                self.fail(cwhere, f"{probe} missing")
                continue
            kind = "tcpSocket" if self.args.tls else "grpc"
            if kind not in p:
                self.fail(cwhere, f"{probe} is not a {kind} probe: {sorted(p)}")
                continue
            if port is not None and p[kind].get("port") != port:
                self.fail(cwhere, f"{probe}.{kind}.port {p[kind].get('port')} != {port}")
            if self.args.tls and "grpc" in p:
                self.fail(cwhere, f"{probe} is gRPC on a TLS port (kubelet speaks plaintext)")

        self.check_resources(cwhere, c)
        self.check_security(cwhere, pod, c)
        if pod.get("terminationGracePeriodSeconds", 30) < 60:
            self.fail(where, "terminationGracePeriodSeconds < 60 leaves no time "
                             "for the SIGTERM checkpoint")

        # --run-dir on a volumeClaimTemplate.
        run_dir = self.arg_value(args, "--run-dir")
        vcts = spec.get("volumeClaimTemplates", [])
        if not vcts:
            self.fail(where, "no volumeClaimTemplates")
        if run_dir is None:
            self.fail(cwhere, "no --run-dir")
        else:
            mount = next((m for m in c.get("volumeMounts", [])
                          if m["mountPath"].rstrip("/") == run_dir.rstrip("/")), None)
            names = [v["metadata"]["name"] for v in vcts]
            if mount is None or mount["name"] not in names:
                self.fail(cwhere, f"--run-dir {run_dir} is not the mount of a "
                                  f"volumeClaimTemplate {names}")
            elif mount.get("readOnly"):
                self.fail(cwhere, f"run dir mount {run_dir} is read-only")
        for v in vcts:
            if "storage" not in v["spec"].get("resources", {}).get("requests", {}):
                self.fail(where, f"volumeClaimTemplate {v['metadata']['name']} "
                                 "has no storage request")

        # --config from a generated ConfigMap holding valid JSON.
        cfg = self.arg_value(args, "--config")
        if cfg is None:
            self.fail(cwhere, "no --config")
        else:
            vol, rel = self.mount_for(c, volumes, cfg)
            if vol is None or "configMap" not in vol:
                self.fail(cwhere, f"--config {cfg} is not inside a ConfigMap volume")
            else:
                cm = self.find("ConfigMap", vol["configMap"]["name"])
                if cm is None:
                    self.fail(cwhere, f"ConfigMap {vol['configMap']['name']} "
                                      "is not in the rendering")
                elif rel not in cm.get("data", {}):
                    self.fail(f"ConfigMap/{cm['metadata']['name']}",
                              f"no key {rel} (has {sorted(cm.get('data', {}))})")
                else:
                    try:
                        conf = json.loads(cm["data"][rel])
                        if not isinstance(conf, dict):
                            raise ValueError("not a JSON object")
                        self.config = conf
                    except ValueError as e:
                        self.fail(f"ConfigMap/{cm['metadata']['name']}",
                                  f"{rel} is not a JSON object: {e}")

        # --token-file from a Secret.
        tok = self.arg_value(args, "--token-file")
        token = None
        if tok is None:
            self.fail(cwhere, "no --token-file")
        else:
            token = self.secret_key(cwhere, c, volumes, tok)

        if self.args.tls:
            for flag in ("--tls-cert", "--tls-key"):
                f = self.arg_value(args, flag)
                if f is None:
                    self.fail(cwhere, f"no {flag}")
                else:
                    self.secret_key(cwhere, c, volumes, f)
        else:
            for flag in ("--tls-cert", "--tls-key"):
                if self.arg_value(args, flag) is not None:
                    self.fail(cwhere, f"{flag} given but the check expects no TLS")

        if self.args.gpu:
            gpu = c.get("resources", {}).get("limits", {}).get("nvidia.com/gpu")
            if gpu is None or int(gpu) < 1:
                self.fail(cwhere, "no nvidia.com/gpu limit")
            if not pod.get("nodeSelector") and not pod.get("affinity"):
                self.fail(where, "GPU learner without nodeSelector/affinity")
            if not any("nvidia.com/gpu" in t.get("key", "")
                       for t in pod.get("tolerations", [])):
                self.fail(where, "GPU learner without a nvidia.com/gpu toleration")
            dev = getattr(self, "config", {}).get("learner", {}).get("device", "")
            if not str(dev).startswith("cuda"):
                self.fail(where, f"config learner.device is {dev!r}, expected cuda")

        return {"port": port, "token": token,
                "labels": spec["template"]["metadata"].get("labels", {})}

    def check_service(self, server):
        where = f"Service/{SERVER}"
        svc = self.find("Service", SERVER)
        if svc is None:
            self.fail(where, "missing")
            return None
        spec = svc["spec"]
        sel = spec.get("selector", {})
        if not sel or any(server["labels"].get(k) != v for k, v in sel.items()):
            self.fail(where, f"selector {sel} does not select the server pods")
        ports = [p["port"] for p in spec.get("ports", [])]
        if server["port"] is not None:
            match = [p for p in spec.get("ports", []) if p["port"] == server["port"]]
            if not match:
                self.fail(where, f"ports {ports} lack the server port {server['port']}")
            else:
                tp = match[0].get("targetPort", match[0]["port"])
                if tp not in (server["port"], "grpc"):
                    self.fail(where, f"targetPort {tp} is not the server port")
        return {"name": SERVER, "ports": ports,
                "namespace": svc["metadata"].get("namespace")}

    # ---- the workers ---------------------------------------------------
    def check_workers(self, server, service):
        where = f"Deployment/{WORKER}"
        dep = self.find("Deployment", WORKER)
        if dep is None:
            self.fail(where, "missing")
            return
        spec = dep["spec"]
        if spec.get("replicas") != self.args.workers:
            self.fail(where, f"spec.replicas is {spec.get('replicas')}, "
                             f"expected {self.args.workers}")
        pod = spec["template"]["spec"]
        cs = [c for c in pod["containers"] if c["name"] == "worker"]
        if len(cs) != 1:
            self.fail(where, "no container named 'worker'")
            return
        c = cs[0]
        cwhere = f"{where} container worker"
        volumes = pod.get("volumes", [])
        args = c.get("args", [])
        cmd = c.get("command", []) + args
        if not cmd or not cmd[0].endswith("/sim_worker"):
            self.fail(cwhere, f"command {c.get('command')} does not run sim_worker")
        env = {e["name"]: e for e in c.get("env", [])}

        def expand(value):
            """$(VAR) reference -> the env entry; None for literals."""
            m = re.fullmatch(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)", value or "")
            if not m:
                return None
            if m.group(1) not in env:
                self.fail(cwhere, f"{value} refers to an undefined env var")
                return None
            return env[m.group(1)]

        # --server $(VAR) with VAR from a ConfigMap key naming the Service.
        srv = self.arg_value(args, "--server")
        if srv is None:
            self.fail(cwhere, "no --server")
        else:
            e = expand(srv)
            ref = (e or {}).get("valueFrom", {}).get("configMapKeyRef")
            if ref is None:
                self.fail(cwhere, f"--server {srv} does not come from a ConfigMap")
            else:
                cm = self.find("ConfigMap", ref["name"])
                if cm is None:
                    self.fail(cwhere, f"ConfigMap {ref['name']} not in the rendering")
                elif ref["key"] not in cm.get("data", {}):
                    self.fail(f"ConfigMap/{ref['name']}", f"no key {ref['key']}")
                else:
                    addr = cm["data"][ref["key"]]
                    m = re.fullmatch(r"([A-Za-z0-9.-]+):(\d+)", addr)
                    if not m:
                        self.fail(f"ConfigMap/{ref['name']}",
                                  f"{ref['key']}={addr!r} is not HOST:PORT")
                    elif service is not None:
                        host, port = m.group(1), int(m.group(2))
                        ns = service["namespace"]
                        ok_hosts = {service["name"]}
                        if ns:
                            ok_hosts |= {f"{service['name']}.{ns}",
                                         f"{service['name']}.{ns}.svc",
                                         f"{service['name']}.{ns}.svc.cluster.local"}
                        if host not in ok_hosts:
                            self.fail(f"ConfigMap/{ref['name']}",
                                      f"host {host} is not the Service {sorted(ok_hosts)}")
                        if port not in service["ports"]:
                            self.fail(f"ConfigMap/{ref['name']}",
                                      f"port {port} is not a Service port {service['ports']}")

        # --token-file: the same Secret key as the server's.
        tok = self.arg_value(args, "--token-file")
        if tok is None:
            self.fail(cwhere, "no --token-file")
        else:
            wt = self.secret_key(cwhere, c, volumes, tok)
            if wt and server and server["token"] and wt != server["token"]:
                self.fail(cwhere, f"token {wt} differs from the server's {server['token']}")

        # --threads: a number or a resourceFieldRef on the CPU limit.
        thr = self.arg_value(args, "--threads")
        if thr is not None and not thr.isdigit():
            e = expand(thr)
            rf = (e or {}).get("valueFrom", {}).get("resourceFieldRef", {})
            if rf.get("resource") not in ("limits.cpu", "requests.cpu"):
                self.fail(cwhere, f"--threads {thr} is neither a number nor the CPU limit")

        if self.args.tls:
            ca = self.arg_value(args, "--tls-ca")
            if ca is None:
                self.fail(cwhere, "no --tls-ca")
            else:
                self.secret_key(cwhere, c, volumes, ca)

        for flag in ("--listen", "--run-dir", "--config", "--spawn-workers"):
            if self.arg_value(args, flag) is not None:
                self.fail(cwhere, f"{flag} is a server flag; workers are stateless")
        if any("persistentVolumeClaim" in v for v in volumes):
            self.fail(where, "workers mount a PersistentVolumeClaim; they must be stateless")
        self.check_resources(cwhere, c)
        self.check_security(cwhere, pod, c)

    def check_network_policies(self, server):
        """Where a NetworkPolicy selects the server, one of its ingress rules
        must admit the worker pods on the server port."""
        dep = self.find("Deployment", WORKER)
        if server is None or dep is None:
            return
        slabels = server["labels"]
        wlabels = dep["spec"]["template"]["metadata"].get("labels", {})

        def selects(sel, labels):
            return all(labels.get(k) == v for k, v in sel.get("matchLabels", {}).items()) \
                and not sel.get("matchExpressions")

        pols = [d for d in self.docs if d["kind"] == "NetworkPolicy" and
                "Ingress" in d["spec"].get("policyTypes", ["Ingress"]) and
                selects(d["spec"].get("podSelector", {}), slabels)]
        for pol in pols:
            where = f"NetworkPolicy/{pol['metadata']['name']}"
            ok = False
            for rule in pol["spec"].get("ingress", []) or []:
                ports = [p.get("port") for p in rule.get("ports", [])] or [None]
                if server["port"] not in ports and None not in ports and "grpc" not in ports:
                    continue
                froms = rule.get("from")
                if not froms or any("podSelector" in f and "namespaceSelector" not in f
                                    and selects(f["podSelector"], wlabels) for f in froms):
                    ok = True
            if not ok:
                self.fail(where, f"selects the server but admits no worker pods on port {server['port']}")

    def check_http(self):
        """The HTTP front (--http: dashboard, JSON API, /metrics): on all
        interfaces, a named container port, a Service port, admitted by the
        server's NetworkPolicies; a ServiceMonitor, where rendered, scrapes
        that port's /metrics with the token Secret."""
        sts = self.find("StatefulSet", SERVER)
        if sts is None:
            return
        c = next((c for c in sts["spec"]["template"]["spec"]["containers"] if c["name"] == "server"), None)
        if c is None:
            return
        where = f"StatefulSet/{SERVER} container server"
        http = self.arg_value(c.get("args", []), "--http")
        if http is None:
            return
        m = re.fullmatch(r"0\.0\.0\.0:(\d+)", http)
        if not m:
            self.fail(where, f"--http {http} is not 0.0.0.0:PORT (unreachable in-cluster)")
            return
        port = int(m.group(1))
        cport = next((p for p in c.get("ports", []) if p["containerPort"] == port), None)
        if cport is None or cport.get("name") != "http":
            self.fail(where, f"--http port {port} is not a containerPort named 'http'")
        svc = self.find("Service", SERVER)
        sport = next((p for p in (svc or {}).get("spec", {}).get("ports", [])
                      if p.get("targetPort") in (port, "http")), None)
        if sport is None:
            self.fail(f"Service/{SERVER}", f"no port targets the HTTP port {port}")
        for pol in [d for d in self.docs if d["kind"] == "NetworkPolicy" and
                    d["metadata"]["name"] == SERVER]:
            ports = [p.get("port") for r in pol["spec"].get("ingress", []) or [] for p in r.get("ports", [])]
            if port not in ports and "http" not in ports:
                self.fail(f"NetworkPolicy/{SERVER}", f"admits no traffic to the HTTP port {port}")
        for sm in [d for d in self.docs if d["kind"] == "ServiceMonitor"]:
            swhere = f"ServiceMonitor/{sm['metadata']['name']}"
            sel = sm["spec"].get("selector", {}).get("matchLabels", {})
            labels = (svc or {}).get("metadata", {}).get("labels", {})
            if not sel or any(labels.get(k) != v for k, v in sel.items()):
                self.fail(swhere, f"selector {sel} does not select Service/{SERVER}")
            for ep in sm["spec"].get("endpoints", []):
                if sport is not None and ep.get("port") != sport.get("name"):
                    self.fail(swhere, f"endpoint port {ep.get('port')} is not the Service's HTTP port "
                                      f"{sport.get('name')}")
                if ep.get("path", "/metrics") != "/metrics":
                    self.fail(swhere, f"endpoint path {ep.get('path')} is not /metrics")
                cred = ep.get("authorization", {}).get("credentials", {})
                if cred.get("name") != "e2eaff-token" or cred.get("key") != "token":
                    self.fail(swhere, "endpoint has no bearer token from Secret e2eaff-token (key token): "
                                      "/metrics answers 401 without it")

    def run(self):
        self.check_namespace()
        server = self.check_server()
        service = self.check_service(server) if server else None
        self.check_workers(server, service)
        self.check_network_policies(server)
        self.check_http()
        return self.errors


def load(text):
    docs = [d for d in yaml.safe_load_all(text) if d]
    for d in docs:
        if not isinstance(d, dict) or "kind" not in d or "metadata" not in d:
            raise ValueError(f"not a Kubernetes object: {str(d)[:80]}")
    return docs


def self_test(docs, args):
    """Each breakage must be caught; the unbroken rendering must pass."""
    def obj(ds, kind, name):
        return next(d for d in ds if d["kind"] == kind and d["metadata"]["name"] == name)

    def server_c(ds):
        return obj(ds, "StatefulSet", SERVER)["spec"]["template"]["spec"]["containers"][0]

    def worker_c(ds):
        return obj(ds, "Deployment", WORKER)["spec"]["template"]["spec"]["containers"][0]

    def set_arg(c, flag, value):
        i = c["args"].index(flag)
        c["args"][i + 1] = value

    def worker_cm(ds):
        ref = next(e for e in worker_c(ds)["env"] if e["name"] == "E2EAFF_SERVER")
        return obj(ds, "ConfigMap", ref["valueFrom"]["configMapKeyRef"]["name"])

    breakages = {
        "server replicas 2": lambda ds: obj(ds, "StatefulSet", SERVER)["spec"].update(replicas=2),
        "no volumeClaimTemplates": lambda ds: obj(ds, "StatefulSet", SERVER)["spec"].pop("volumeClaimTemplates"),
        "listen on localhost": lambda ds: set_arg(server_c(ds), "--listen", "127.0.0.1:50051"),
        "no readiness probe": lambda ds: server_c(ds).pop("readinessProbe"),
        "probe on wrong port": lambda ds: server_c(ds)["livenessProbe"][
            "tcpSocket" if args.tls else "grpc"].update(port=1),
        "no memory limit": lambda ds: server_c(ds)["resources"]["limits"].pop("memory"),
        "root filesystem writable": lambda ds: server_c(ds)["securityContext"].update(readOnlyRootFilesystem=False),
        "run dir not on the PVC": lambda ds: set_arg(server_c(ds), "--run-dir", "/tmp/run"),
        "config not JSON": lambda ds: [cm["data"].update({k: "{not json" for k in cm["data"]})
                                       for cm in ds if cm["kind"] == "ConfigMap"
                                       and cm["metadata"]["name"].startswith("e2eaff-config")],
        "service port differs": lambda ds: obj(ds, "Service", SERVER)["spec"]["ports"][0].update(port=1),
        "worker replicas differ": lambda ds: obj(ds, "Deployment", WORKER)["spec"].update(
            replicas=args.workers + 1),
        "worker server literal": lambda ds: set_arg(worker_c(ds), "--server", "10.0.0.1:50051"),
        "worker server host wrong": lambda ds: worker_cm(ds)["data"].update(E2EAFF_SERVER="elsewhere:50051"),
        "worker token other secret": lambda ds: next(
            v for v in obj(ds, "Deployment", WORKER)["spec"]["template"]["spec"]["volumes"]
            if v["name"] == "token")["secret"].update(secretName="other"),
        "worker runs as root": lambda ds: obj(ds, "Deployment", WORKER)["spec"]["template"]["spec"][
            "securityContext"].update(runAsNonRoot=False),
        "worker keeps capabilities": lambda ds: worker_c(ds)["securityContext"].update(capabilities={}),
        "network policy blocks workers": lambda ds: [
            r.update(ports=[{"protocol": "TCP", "port": 1}])
            for d in ds if d["kind"] == "NetworkPolicy"
            for r in d["spec"].get("ingress", []) or []],
    }
    breakages["http on localhost"] = lambda ds: set_arg(server_c(ds), "--http", "127.0.0.1:8080")
    breakages["http port not exposed"] = lambda ds: server_c(ds).update(
        ports=[p for p in server_c(ds)["ports"] if p["name"] != "http"])
    breakages["service lacks the http port"] = lambda ds: obj(ds, "Service", SERVER)["spec"].update(
        ports=[p for p in obj(ds, "Service", SERVER)["spec"]["ports"] if p["name"] != "http"])
    if any(d["kind"] == "ServiceMonitor" for d in docs):
        breakages["servicemonitor without token"] = lambda ds: [
            ep.pop("authorization") for d in ds if d["kind"] == "ServiceMonitor" for ep in d["spec"]["endpoints"]]
    if args.tls:
        breakages["grpc probe on TLS port"] = lambda ds: server_c(ds).update(
            readinessProbe={"grpc": {"port": 50051}, "tcpSocket": {"port": 50051}})
        breakages["worker without --tls-ca"] = lambda ds: worker_c(ds).update(
            args=[a for a in worker_c(ds)["args"] if "tls" not in a])
    if args.gpu:
        breakages["no gpu limit"] = lambda ds: server_c(ds)["resources"]["limits"].pop("nvidia.com/gpu")

    base_errors = Checker(docs, args).run()
    if base_errors:
        print("self-test: the unbroken rendering fails:", *base_errors, sep="\n  ")
        return 1
    missed = []
    for name, brk in breakages.items():
        ds = copy.deepcopy(docs)
        brk(ds)
        if not Checker(ds, args).run():
            missed.append(name)
    if missed:
        print("self-test: breakages not caught:", *missed, sep="\n  ")
        return 1
    print(f"self-test: all {len(breakages)} breakages caught")
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--render", help="rendered YAML (default: stdin)")
    ap.add_argument("--workers", type=int, required=True,
                    help="expected worker Deployment replicas")
    ap.add_argument("--namespace", help="expected namespace of every object")
    ap.add_argument("--tls", action="store_true", help="expect the TLS component")
    ap.add_argument("--gpu", action="store_true", help="expect a GPU learner")
    ap.add_argument("--self-test", action="store_true")
    args = ap.parse_args()
    try:
        text = open(args.render).read() if args.render else sys.stdin.read()
        docs = load(text)
    except (OSError, ValueError, yaml.YAMLError) as e:
        print(f"check_k8s: cannot read the rendering: {e}", file=sys.stderr)
        return 2
    if args.self_test:
        return self_test(docs, args)
    errors = Checker(docs, args).run()
    for e in errors:
        print(e)
    if not errors:
        kinds = sorted(f"{d['kind']}/{d['metadata']['name']}" for d in docs)
        print(f"check_k8s: {len(docs)} objects pass: {', '.join(kinds)}")
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
