"""No library warning in the command line's output (issue 20): `pidac analyze` on the Eq. 1
reading where SciPy's Lyapunov solver warned ("eigenvalue pair whose sum is very close to or
exactly zero"; PID-DAC+SI with memory = "dac", lpf_position = "none", a row of the report's
sweep) prints its verdict and nothing on stderr, with Python's default warning filter."""
from __future__ import annotations

import os
import subprocess
import sys
import warnings

import pidac
from pidac.analysis.analyze import analyze


def _scenario():
    return pidac.load_scenario("fig8-pidac-si-vertical").with_(controller={"memory": "dac", "lpf_position": "none"})


def test_analysis_of_that_reading_raises_no_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # a warning anywhere in the analysis fails here
        a = analyze(_scenario())
    assert a.noise_gain > 0 and a.max_pole_modulus > 0


def test_pidac_analyze_prints_no_warning(tmp_path):
    show = subprocess.run([sys.executable, "-m", "pidac", "scenarios", "--show", "fig8-pidac-si-vertical"],
                          capture_output=True, text=True, timeout=300)
    assert show.returncode == 0
    text = show.stdout.replace('memory = "applied"', 'memory = "dac"').replace(
        'lpf_position = "dac-path"', 'lpf_position = "none"')
    assert 'memory = "dac"' in text and 'lpf_position = "none"' in text
    f = tmp_path / "dac-none.toml"
    f.write_text(text)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    r = subprocess.run([sys.executable, "-W", "default", "-m", "pidac", "analyze", str(f)],
                       capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "Warning" not in r.stdout
    assert "STABLE" in r.stdout or "UNSTABLE" in r.stdout
