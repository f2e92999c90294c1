"""The Python filter's parameters (ctfsil.navfilter.NavParams, derived in Python from the
scenario's `sensors` and `nav` sections with the unit conversions of docs/navigation.md §2,
§3.3, §3.5) against the ground tool's dump of the table's navigation block (`ctf-gen
--scenario FILE --nav-json`), and the filter's own defaults against the loader's.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ctfsil import navfilter as nf
from ctfsil.paths import REPO
from ctfsil.scenario import Nav, load_scenario
from ctfsil.sil import binary

NAV_SCENARIO = REPO / "harness" / "scenarios" / "paper-tuned-nav.json"
ULP4 = 4.0 * np.finfo(float).eps  # the two sides convert in a different order


def _dump(path: Path) -> dict:
    r = subprocess.run([str(binary("ctf-gen")), "--scenario", str(path), "--nav-json"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _variant(tmp_path: Path) -> Path:
    """paper-tuned-nav with every nav key and the sensor timing away from its default."""
    doc = json.loads(NAV_SCENARIO.read_text())
    doc["sensors"]["od"].update(sigma=[50, 60, 70, 2e-3, 3e-3, 4e-3], interval_s=43200,
                                latency_s=7200)
    doc["sensors"]["range"].update(sigma=[0.02], interval_s=20)
    doc["sensors"]["angles"].update(sigma=[1e-5, 2e-5], interval_s=30, latency_s=10)
    doc["nav"] = {"p0_sigma": [2e3, 3e3, 4e3, 2e-3, 3e-3, 0.02, 2e-3, 3e-3, 4e-3, 2e-6, 3e-6,
                               2e-3, 1e-7, 2e-7, 3e-7, 2e-9, 3e-9, 5e-8],
                  "tau_a_s": 43200, "sigma_a": [1e-7, 2e-7, 3e-7, 2e-9, 3e-9, 5e-8],
                  "q": [1e-13, 2e-13, 3e-13, 1e-21, 2e-21, 1e-14],
                  "bias_sigma": [10, 20, 30, 1e-4, 2e-4, 3e-4, 0.005, 5e-5, 6e-5],
                  "gate": [30, 12, 15], "reject_hold": 7, "reject_safe": 70}
    out = tmp_path / "variant.json"
    out.write_text(json.dumps(doc))
    return out


@pytest.mark.parametrize("which", ["paper-tuned-nav", "variant"])
def test_params_match_the_ground_tool(which: str, tmp_path: Path) -> None:
    path = NAV_SCENARIO if which == "paper-tuned-nav" else _variant(tmp_path)
    d = _dump(path)
    p = nf.NavParams.from_scenario(load_scenario(path))
    assert d["enabled"] == 1

    def close(ours: object, theirs: object) -> None:
        a, b = np.asarray(ours, float), np.asarray(theirs, float)
        assert a.shape == b.shape
        assert np.all(np.abs(a - b) <= ULP4 * np.abs(b)), (a, b)

    close(p.D[:nf.NXI], d["p0_sigma"])
    close(p.tau_a, d["tau_a"])
    close(p.sigma_a, d["sigma_a"])
    close(p.q, d["q"])
    close(p.sensor_sigma, d["r_sigma"])
    close(p.bias_sigma, d["bias_sigma"])
    close(p.gate, d["gate"])
    close(p.T_od, d["od_interval"])
    close(p.latency, d["latency_max"])
    assert (p.reject_hold, p.reject_safe) == (d["reject_hold"], d["reject_safe"])


def test_docs_defaults_are_the_loaders() -> None:
    """The defaults the Python filter takes for a partial `nav` mapping (docs/navigation.md
    §3.5) are those of the loader (config/ctf_nav_defaults.h)."""
    ours = nf.nav_config({})
    ref = Nav()
    for f in ("p0_sigma", "tau_a_s", "sigma_a", "q", "bias_sigma", "gate", "reject_hold",
              "reject_safe"):
        assert np.allclose(np.asarray(getattr(ours, f), float),
                           np.asarray(getattr(ref, f), float), rtol=1e-15, atol=0.0), f
