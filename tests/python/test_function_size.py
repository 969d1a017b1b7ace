"""The drying and coupling stages stay readable: no function in coupler/src/drying or
coupler/src/coupling longer than 80 lines of code or of cyclomatic complexity over 30
(lizard's counts). A function that grows past either is split along its steps, as
Drying's parts and transfer_liquid's phases are."""
import subprocess
import sys

from conftest import ROOT

MAX_LINES, MAX_COMPLEXITY = 80, 30
CHECKED = ["coupler/src/drying", "coupler/src/coupling"]


def test_no_function_is_too_long_or_too_branched():
    p = subprocess.run([sys.executable, "-m", "lizard", "-l", "cpp", "-w", "-L", str(MAX_LINES), "-C",
                        str(MAX_COMPLEXITY), *[str(ROOT / d) for d in CHECKED]],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode in (0, 1), p.stderr  # 1: warnings found
    offenders = [line for line in p.stdout.splitlines() if "warning:" in line]
    assert not offenders, "\n".join(offenders)


def test_the_check_sees_an_oversized_function(tmp_path):
    """The check is live: a generated function of 100 lines and 40 branches is reported."""
    body = "\n".join(f"  if (x == {k}) y += {k};" for k in range(40)) + "\n" + "\n".join(
        f"  y += {k};" for k in range(60))
    (tmp_path / "big.cpp").write_text(f"int big(int x) {{\n  int y = 0;\n{body}\n  return y;\n}}\n")
    p = subprocess.run([sys.executable, "-m", "lizard", "-l", "cpp", "-w", "-L", str(MAX_LINES), "-C",
                        str(MAX_COMPLEXITY), str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert "big has" in p.stdout, p.stdout
