#!/usr/bin/env python3
"""Sorts ThreadSanitizer reports (TSAN_OPTIONS log_path files) by whose code
made the two racing accesses. The Debian libraries (gRPC, Abseil, Protobuf,
LibTorch, OpenMP) are not instrumented: TSan sees their memory accesses only
through its interceptors (malloc, memcpy, ...) and none of their
synchronisation, so a report whose accesses are made inside them says nothing
about this project. For each access stack the first frame that is neither
TSan's runtime nor a libstdc++ template decides: a file of this source tree
(our code, instrumented) or anything else (a library's code, or a library's
header inlined into ours: gRPC and Protobuf hand messages between threads
with synchronisation TSan cannot see).

  project    both accesses in instrumented code: a race of ours (fails)
  boundary   one access in instrumented code, one in a library (printed for
             reading; fails unless its key is explained in the allow file)
  library    both accesses inside uninstrumented libraries (counted only), or
             one access inside a library's private memory (below)

A library's private memory: Abseil's mutex deadlock detector keeps its graph
(GraphCycles) in an arena it maps and unmaps by raw syscalls, which TSan does
not see, and no code outside Abseil ever touches it. A report with one access
there is about that arena whatever the other stack says: its project frames
come from unwinding by frame pointers through a library built without them
(one such report named a sleep in WorkerClient::Run). The programs switch the
detector off (platform/mutex_checks.h); the test binaries, which do not,
still run it.

  classify_reports.py [--allow FILE] LOG...
Prints counts per class, then each distinct project / boundary report (its
two top frames); last line PASS (no project race, every boundary allowed) or
FAIL. Exit 0 on PASS, 1 on FAIL.
"""
import argparse
import collections
import os
import re
import sys

FRAME = re.compile(r"^\s+#(\d+) (.*) \((\S+?)\+0x[0-9a-f]+\)\s*$")


def access_stacks(report):
    """The two access stacks: lists of (function+location, module)."""
    stacks, cur = [], None
    for line in report.splitlines():
        s = line.strip()
        if re.match(r"^(Previous )?(atomic )?(read|write|Read|Write|Atomic read|Atomic write)\b.* by ", s):
            cur = []
            stacks.append(cur)
            continue
        if cur is None:
            continue
        m = FRAME.match(line)
        if m:
            cur.append((m.group(2), m.group(3)))
        elif s == "" and cur:
            cur = None
    return stacks[:2]


def deciding_frame(stack, root):
    """The frame that owns an access: the first one that is neither TSan's
    runtime nor a libstdc++ template (those act for their caller)."""
    for fn, module in stack:
        if module.startswith("libtsan") or "/include/c++/" in fn:
            continue
        return fn, module
    return None, None


def is_ours(frame, root):
    """A source file of the tree, not one generated into a build directory:
    protoc's message classes are built and parsed by gRPC's own threads."""
    fn, module = frame
    if fn is None or ".so" in module or (" " + root + "/") not in fn:
        return False
    rel = fn.split(" " + root + "/", 1)[1]
    return not rel.startswith("build")


PRIVATE_LIBRARY_FRAMES = ("synchronization_internal::GraphCycles::",)


def in_private_library_memory(frame):
    fn, module = frame
    return fn is not None and ".so" in module and any(p in fn for p in PRIVATE_LIBRARY_FRAMES)


def classify(report, root):
    stacks = access_stacks(report)
    tops = [deciding_frame(s, root) for s in stacks]
    inst = [is_ours(t, root) for t in tops]
    kind = "project" if len(inst) == 2 and all(inst) else "boundary" if any(inst) else "library"
    if kind == "boundary" and any(in_private_library_memory(t) for t in tops):
        kind = "library"
    key = " | ".join(re.sub(r"\s+\S+:\d+(:\d+)?$", "", fn or "?")[:140] for fn, _ in tops)
    where = " | ".join((fn or "?")[:200] for fn, _ in tops)
    return kind, key, where


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--allow", help="file of boundary keys (one per line, '#' comments) known to be benign")
    p.add_argument("--root", default=os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..")),
                   help="source tree: frames whose file lies under it are this project's code")
    p.add_argument("logs", nargs="*")
    a = p.parse_args()
    allowed = set()
    if a.allow:
        for line in open(a.allow):
            line = line.split("#", 1)[0].strip()
            if line:
                allowed.add(line)
    counts = collections.Counter()
    distinct = collections.defaultdict(collections.Counter)
    example = {}
    for path in a.logs:
        text = open(path, errors="replace").read()
        for rep in text.split("==================\n"):
            if "WARNING: ThreadSanitizer" not in rep:
                continue
            kind, key, where = classify(rep, a.root)
            counts[kind] += 1
            distinct[kind][key] += 1
            example.setdefault(key, (path, where))
    print("reports: %d project, %d boundary, %d library (in %d log files)" %
          (counts["project"], counts["boundary"], counts["library"], len(a.logs)))
    bad = 0
    for kind in ("project", "boundary"):
        for key, n in distinct[kind].most_common():
            ok = kind == "boundary" and key in allowed
            bad += 0 if ok else 1
            print("%-8s %5d  %s%s\n          e.g. %s: %s" % (kind, n, key, "  (allowed)" if ok else "",
                                                            example[key][0], example[key][1]))
    print("PASS" if bad == 0 else "FAIL")
    sys.exit(0 if bad == 0 else 1)


if __name__ == "__main__":
    main()
