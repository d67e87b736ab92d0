"""NodeProcess keeps a process's stderr: in the file it is given (a run's logs/), or in a
temporary file whose text outlives it, so that nothing is left in /tmp after `stop`."""
import os
import sys

from vuf_bringup.process import NodeProcess

SAY = [sys.executable, "-c", "import sys; print('first line', file=sys.stderr); print('last line', file=sys.stderr)"]


def test_a_given_log_file_is_kept_after_stop(tmp_path):
    log = tmp_path / "logs" / "talker.log"
    proc = NodeProcess("talker", SAY, {}, stderr_path=log)
    proc.popen.wait(timeout=60)
    result = proc.stop()
    assert result.returncode == 0 and result.signal_used == "exited"
    assert log.read_text().splitlines() == ["first line", "last line"]
    assert proc.stderr_tail(1) == "last line"


def test_a_temporary_log_is_removed_at_stop_and_its_tail_kept(tmp_path):
    proc = NodeProcess("talker (composed)", SAY, {})
    proc.popen.wait(timeout=60)
    temporary = proc._stderr.name
    assert proc.stderr_tail() == "first line\nlast line"
    proc.stop()
    assert proc.stderr_path is None
    assert not os.path.exists(temporary), "left in the temporary directory"
    assert proc.stderr_tail(5) == "first line\nlast line"
