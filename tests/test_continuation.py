"""Route-generic continuation in θ (continuum/continuation.py): θ_max for any route, work budgets."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from continuum import bvp, continuation
from continuum.model import EKTModel
from continuum.result import SolveResult


def _fake_profile(nu_max=0.55, T_min=0.1, nu_t=0.3):
    z = np.linspace(1.5, 10.0, 11)
    nu = np.full_like(z, nu_max)
    nu[-1] = nu_t
    return {"z": z, "nu": nu, "s": np.ones_like(z), "u": z, "Q": 0 * z, "T": np.full_like(z, T_min), "p": z}


class FakeRoute:
    """A route with a known existence boundary: "ok" iff θ < edge; records the guesses it gets."""

    def __init__(self, edge, **prof):
        self.edge, self.prof, self.calls = edge, prof, []

    def __call__(self, model, guess=None, **opts):
        self.calls.append((model.theta_deg, guess is not None, guess.model.get("theta_deg") if guess else None))
        if model.theta_deg < self.edge:
            return SolveResult("ok", "fake", "fake", model.to_dict(), _fake_profile(**self.prof))
        return SolveResult("no_steady_state", "fake", "fake", model.to_dict())


def test_theta_max_brackets_a_known_edge_to_the_resolution():
    route = FakeRoute(27.33)
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=route, resolution=0.1)
    assert 27.33 - 0.1 <= out["theta_max"] < 27.33
    lo, hi = out["bracket"]
    assert hi - lo <= 0.1 and lo < 27.33 <= hi
    assert out["limit"] == "fold"
    # every solve after the first is started from a converged neighbour at a smaller θ, or is
    # the unguided retry of a guided step that failed at the same θ
    first, *rest = route.calls
    assert not first[1]
    for prev, (th, g, gt) in zip(route.calls, rest):
        assert (g and gt < th) or (not g and prev[0] == th and prev[1] and prev[0] >= 27.33)


@pytest.mark.parametrize("prof,limit", [({"nu_max": 0.5895}, "nu_b_to_nu_c"), ({"T_min": 1e-7}, "T_to_0"),
                                        ({"nu_t": 0.01}, "top_layer_dilutes")])
def test_theta_max_reports_the_nature_of_the_limit(prof, limit):
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=FakeRoute(25.0, **prof))
    assert out["limit"] == limit


def test_theta_max_without_any_solution_steps_down_then_says_so():
    route = FakeRoute(-1.0)
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=24), route=route, theta_lo=18.0)
    assert out["theta_max"] is None and out["limit"] == "no_solution"
    assert [c[0] for c in route.calls] == [24.0, 22.0, 20.0, 18.0]


@pytest.mark.parametrize("en", [0.5, 0.7])
def test_theta_max_algebraic_route_matches_closed_form(en):
    # Eq. 44 decreases with ν above 0.49 and is valid only there, so eq. 45 has a root iff
    # tan θ ≤ s/p(0.49) = [6(1−ε²)J/(5πF²)]^½ with the dense-limit J, F (reference notes).
    m = EKTModel(en=en, theta_deg=20)
    J = (1 + en) / 2 + math.pi / 4 * (1 + en) * (3 * en - 1) / (13 - en)
    F = (1 + en) / 2
    expected = math.degrees(math.atan(math.sqrt(6 * (1 - m.eps**2) * J / (5 * math.pi * F**2))))
    out = continuation.theta_max(m, route="algebraic", resolution=0.1)
    assert expected - 0.1 <= out["theta_max"] <= expected


def test_theta_max_rejects_bad_resolution():
    with pytest.raises(ValueError, match="resolution"):
        continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route="algebraic", resolution=0.0)
    with pytest.raises(ValueError, match="route"):
        continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route="nope")


class GuidedFails(FakeRoute):
    """A route whose guided solves always fail (a lost branch), while unguided ones succeed."""

    def __call__(self, model, guess=None, **opts):
        if guess is not None:
            self.calls.append((model.theta_deg, True, None))
            return SolveResult("diverged", "lost the branch", "fake", model.to_dict())
        return super().__call__(model, **opts)


def test_theta_max_retries_a_failed_guided_step_unguided():
    route = GuidedFails(26.0)
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=24), route=route, resolution=0.1)
    assert 25.9 <= out["theta_max"] < 26.0


@pytest.mark.slow  # ~3 min: about 20 BVP solves, half of them fresh relaxed starts
def test_bvp_theta_max_on_the_relaxed_top_is_a_real_end():
    # Relaxed top (s_t × 5), where steady solutions exist at 24° (measured): θ_max by guided
    # continuation, then an *unguided* solve (fresh relaxed start) just above θ_max must fail too,
    # so the end is not an artefact of the guided steps.
    # Near the fold the fresh starts no longer reach the branch (measured: an unguided solve *at*
    # θ_max diverges), so the guard that the unguided solver works at all is an unguided "ok"
    # further down the same branch (the continuation's first solve, at 24°), and none above θ_max.
    m = bvp.with_top_shear_scale(EKTModel(en=0.5, theta_deg=24), 5.0)
    out = continuation.theta_max(m, route="bvp", resolution=0.1)
    assert out["theta_max"] is not None and out["theta_max"] >= 24.0
    lo, hi = out["bracket"]
    assert hi - lo <= 0.1
    assert out["at_theta_max"]["h"] > 0
    unguided_ok = [r["theta"] for r in out["trace"] if not r["guided"] and r["status"] == "ok"]
    assert unguided_ok and max(unguided_ok) <= out["theta_max"] + 1e-9
    above = bvp.solve(m.with_(theta_deg=out["theta_max"] + 0.3))
    assert above.status != "ok"


def test_cli_theta_max_json():
    # in-process (same parser and exit code as the command; a subprocess costs ~10 s on a busy machine)
    import contextlib
    import io

    from harness.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["theta-max", "--en", "0.7", "--route", "algebraic", "--top", "full_pressure", "--json"])
    assert rc == 0
    out = json.loads(buf.getvalue())
    assert set(out) >= {"theta_max", "limit", "bracket", "top"} and out["top"] == "full_pressure"
    assert 24.0 < out["theta_max"] < 45.0


def test_theta_max_work_budget_gives_budget_exhausted_not_a_limit():
    # budget in route calls: 2 solves cannot bracket an edge at 27.33 from 22 deg in 1 deg steps
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=FakeRoute(27.33), max_solves=2)
    assert out["limit"] == "budget_exhausted" and out["theta_max"] == 23.0


class Exhausted(FakeRoute):
    """A route that runs out of its own work budget above 24.5 deg."""

    def __call__(self, model, guess=None, **opts):
        if model.theta_deg > 24.5:
            return SolveResult("diverged", "budget", "fake", model.to_dict(), extra={"reason": "budget_exhausted"})
        return super().__call__(model, guess=guess, **opts)


def test_a_route_out_of_budget_is_never_read_as_the_end_of_the_branch():
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=Exhausted(30.0))
    assert out["limit"] == "budget_exhausted" and out["theta_max"] == 24.0


def test_theta_max_verdict_does_not_depend_on_the_clock(monkeypatch):
    import types

    ref = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=FakeRoute(27.33), resolution=0.1)
    real = continuation.time.monotonic
    t0 = real()
    monkeypatch.setattr(continuation, "time", types.SimpleNamespace(monotonic=lambda: t0 + 10 * (real() - t0)))
    out = continuation.theta_max(EKTModel(en=0.7, theta_deg=22), route=FakeRoute(27.33), resolution=0.1)
    assert (out["theta_max"], out["limit"], out["bracket"]) == (ref["theta_max"], ref["limit"], ref["bracket"])


def _imports(path):
    import ast

    tree = ast.parse(Path(path).read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            out |= {(node.module or "") + ":" + a.name for a in node.names} if node.level else {node.module}
        elif isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
    return out


def test_continuation_is_route_generic_and_bvp_does_not_import_it():
    # no bvp <-> continuation cycle; continuation depends on continuum.routes only
    root = Path(continuation.__file__).parent
    cont = _imports(root / "continuation.py")
    assert not any("bvp" in i for i in cont), cont
    for name in ("bvp.py", "bvp_start.py", "bvp_system.py"):
        assert not any("continuation" in i for i in _imports(root / name)), name
    assert not hasattr(bvp, "_TopShearModel") and not hasattr(continuation, "top_shear_diagnostic")
