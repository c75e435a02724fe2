#!/usr/bin/python3
"""The demo's per-volume cost of --igtl (docs/slicer.md, "Figures"): runs ioct-demo on the same navigations
(air, --trials N, seed 5) without and then with --igtl tcp:127.0.0.1:0 and a client that reads every message
(igtl_client.py, without checking CRCs), and prints per run the medians of the trials' timing_ms (pose, the
first volume's estimate; acquire, waiting for the volumes; replan and verify, which acquire and estimate 3
volumes at rest each) and the demo's OpenIGTLink summary (its volume copies). Not a test: a measurement.
Usage: demo_igtl_timing.py IOCT_DEMO WORK_DIR [TRIALS [igtl-first]] (igtl-first: the run with --igtl first, to
tell the order's effect on a shared machine from the bridge's)"""
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import threading

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import igtl_client  # noqa: E402


def run(demo, work, trials, igtl):
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    command = [demo, "--trials", str(trials), "--seed", "5", "--experiments", "air", "--json", "demo.json",
               "--plot", "", "--run-dir", "run"] + (["--igtl", "tcp:127.0.0.1:0"] if igtl else [])
    process = subprocess.Popen(command, cwd=work, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    lines, received = [], {"messages": 0, "bytes": 0}
    reader = None
    for line in process.stdout:
        lines.append(line)
        found = re.search(r"listening on tcp:127\.0\.0\.1:(\d+)", line)
        if found:
            client = igtl_client.Client(int(found.group(1)))

            def read():
                try:
                    while True:
                        message = client.receive(timeout_s=900)
                        if message is None:
                            return
                        received["messages"] += 1
                        received["bytes"] += 58 + len(message.body)
                except ConnectionError:
                    return

            reader = threading.Thread(target=read)
            reader.start()
    process.wait()
    if reader:
        reader.join()
    with open(os.path.join(work, "demo.json")) as f:
        trials_json = [t for t in json.load(f)["trials"] if t["ok"]]
    summary = {key: statistics.median(t["timing_ms"][key] for t in trials_json)
               for key in ("pose", "acquire", "replan", "verify")} if trials_json else {}
    igtl_line = next((line.strip() for line in lines if line.startswith("OpenIGTLink:")), "")
    return len(trials_json), summary, igtl_line, received


def main():
    demo, work = os.path.abspath(sys.argv[1]), sys.argv[2]
    trials = int(sys.argv[3]) if len(sys.argv) > 3 else 3
    order = (True, False) if len(sys.argv) > 4 and sys.argv[4] == "igtl-first" else (False, True)
    for igtl in order:
        ok, summary, igtl_line, received = run(demo, os.path.join(work, "igtl" if igtl else "plain"), trials, igtl)
        print(f"{'with --igtl' if igtl else 'without --igtl'}: {ok}/{trials} navigations ok; median ms: " +
              ", ".join(f"{k} {v:.1f}" for k, v in summary.items()))
        if igtl:
            print(f"  {igtl_line}")
            print(f"  the client read {received['messages']} messages, {received['bytes'] / 1e6:.0f} MB")


if __name__ == "__main__":
    main()
