"""The layering verdict between segments: record the layering order of each tilted segment's end
state, and end a run whose flow crystallized into sliding layers as ``ordered`` — at once, or,
with ``past_ordering``, after watching the flow that long past its first ordering (the ``watch``
phase) to see whether it melts again.

Units d = ρ_p = g = 1 (times in (d/g)^½, heights and spacings in d). The order parameter and the
rule for "ordered" are `harness.dem.order`'s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import order
from .spec import RunSpec
from .state import RunState


def check(spec: RunSpec, st: RunState, end_z: str | None, notes: list[str]) -> bool:
    """Record the layering of the segment's end state (heights in ``end_z``, a .npy the engine
    wrote; read, then deleted); end the run as ``ordered`` (and return True) once
    `order.ordered_since` says so (consecutive ordered checks over a time span). With
    ``past_ordering``, `watch_past_ordering` decides instead. True means the phase machine's usual
    advance is skipped."""
    path = Path(end_z) if end_z else None
    if path is None or not path.exists():
        return False
    try:
        lay = order.layering(np.load(path), base_top=order.base_top(spec.eff.n_base))
    except (ValueError, OSError):
        return False
    finally:
        path.unlink(missing_ok=True)
    st.setdefault("order", []).append(dict(lay.to_dict(), t=st.t))
    t_ord = order.ordered_since(st.order)
    if spec.past_ordering > 0:
        return watch_past_ordering(spec, st, t_ord, notes)
    if t_ord is None:
        return False
    last = st.order[-1]
    st.update(phase="done", final_status="ordered", t_ordered=t_ord,
              final_message=f"the flow crystallized into sliding layers: layering order psi_z = {last['psi']:.2f} "
              f">= {order.ORDERED_PSI} (layer spacing {last['spacing']:.3f} d) at every check since t = {t_ord:.4g} "
              f"(d/g)^1/2; stopped, not averaged (a disordered-flow theory does not describe this state)")
    return True


def watch_past_ordering(spec: RunSpec, st: RunState, t_ord: float | None, notes: list[str]) -> bool:
    """With ``past_ordering``: at the first ordering switch to the ``watch`` phase (no steady
    test, no averaging) and keep flowing until ``past_ordering`` after it; then end the run
    ``ordered`` with the episodes since the first ordering (`order.intermittency`). Returns
    whether the phase machine's usual advance is to be skipped."""
    past = spec.past_ordering
    if st.t_first_ordered is None:
        if t_ord is None:
            return False
        st.update(phase="watch", t_first_ordered=t_ord)
        notes.append(f"ordered from t = {t_ord:.4g} (d/g)^1/2; watched for {past:g} more")
    if st.t < st.t_first_ordered + past - spec.t_eps:
        return True
    stats = order.intermittency(st.order, since=st.t_first_ordered)
    frac = stats["fraction_ordered"]
    st.update(phase="done", final_status="ordered", t_ordered=st.t_first_ordered, intermittency=stats,
              final_message=(f"the flow crystallized into sliding layers from t = {st.t_first_ordered:.4g} "
                             f"(d/g)^1/2 and was watched for {past:g} (d/g)^1/2 more: ordered "
                             f"{100 * frac:.0f} % of that time, {len(stats['ordered_episodes'])} ordered and "
                             f"{len(stats['disordered_episodes'])} disordered episode(s); "
                             + ("it melted again" if stats["melted_again"] else "it did not melt again")
                             + "; not averaged"))
    return True
