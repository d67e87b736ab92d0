"""Test helper: what the kernel says of a process's threads."""
import os
from pathlib import Path

SCHED_OTHER, SCHED_FIFO = 0, 1  # the policy field of /proc/<pid>/task/<tid>/stat


def thread_policies(pid: int) -> dict:
    """{tid: (policy, rt_priority)} of every thread of `pid` (stat fields 41 and 40)."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        fields = Path(f"/proc/{pid}/task/{tid}/stat").read_text().rpartition(")")[2].split()
        out[int(tid)] = (int(fields[38]), int(fields[37]))  # counted from field 3 (state)
    return out


def fifo_permitted() -> bool:
    """Whether a process of ours may take SCHED_FIFO here (root, CAP_SYS_NICE or rtprio)."""
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-c", "import os; os.sched_setscheduler(0, os.SCHED_FIFO, "
                           "os.sched_param(1))"], capture_output=True).returncode == 0
