"""The account of an episode shown at its end: what you were asked, what happened,
what the NPC did and why the episode ended.

Pure: built from the client's model (its quest, the last state's ``episode_ended``
event) and the ``episode_end`` message's outcome and metrics, so the curses screen,
the ``--plain`` lines and the tests share it.
"""

from __future__ import annotations

import textwrap
from collections.abc import Mapping
from typing import Any

from human_client.render import ClientModel, quest_text

__all__ = ["end_reason_text", "episode_account"]


def end_reason_text(reason: Any, detail: str = "", seconds: float | None = None) -> str:
    """Why an episode ended, in words (from the world's ``reason`` and the event's ``detail``)."""
    if reason == "end_condition":
        what = detail.replace("_", " ").strip()
        return f"{what} (the scenario ends when that happens)" if what else "the scenario's end condition held"
    if reason == "goals":
        return "everyone reached their goal"
    if reason == "deadlock":
        return "deadlock: everyone was blocked and no one moved" + (f" ({detail})" if detail else "")
    if reason == "max_ticks":
        return "time ran out" + (f" after {seconds:.0f} s" if seconds is not None else "")
    if reason in (None, ""):
        return "the server stopped the episode (its tick limit, or shutdown)"
    return str(reason).replace("_", " ")


def _agents(d: Any) -> Mapping[str, Any]:
    agents = d.get("agents") if isinstance(d, Mapping) else None
    return agents if isinstance(agents, Mapping) else {}


def _secs(ticks: Any, hz: float) -> str:
    try:
        return f"{float(ticks) / hz:.1f} s" if hz > 0 else f"{int(ticks)} ticks"
    except (TypeError, ValueError):
        return "?"


def episode_account(model: ClientModel, width: int = 80) -> list[str]:
    """The end-of-episode account for ``model.you``, wrapped to ``width`` columns.

    Args:
        model: the client's view, after ``episode_end`` (``model.ended``) came.
        width: columns available.

    Returns:
        Lines: a heading, then "What you were asked", "What happened", "What the NPC
        did" and "Why it ended" (each only as far as the server told).
    """
    end = model.ended
    outcome = end.outcome if end is not None else None
    metrics = end.metrics if end is not None else None
    hz = model.tick_hz
    agents, measures = _agents(outcome), _agents(metrics)
    mine = agents.get(model.you) if model.you is not None else None
    ticks = outcome.get("ticks") if isinstance(outcome, Mapping) else None
    out: list[str] = [f"Episode over after {_secs(ticks, hz)}." if ticks is not None else "Episode over."]

    def para(title: str, text: str) -> None:
        out.append("")
        out.append(title)
        out.extend(textwrap.wrap(text, max(20, width - 3), initial_indent="  ", subsequent_indent="  ") or [""])

    if model.you is not None:
        para("What you were asked", quest_text(model.quest if model.quest is not None else (mine or {}).get("goal")))
    if isinstance(mine, Mapping) and "goal_reached" in mine:
        if mine["goal_reached"]:
            happened = "You made it."
        else:
            happened = "You did not make it."
        m = measures.get(model.you) or {}
        if m.get("ticks_blocked"):
            happened += f" You were blocked for {_secs(m['ticks_blocked'], hz)}."
        para("What happened", happened)
    for aid, a in agents.items():
        if not isinstance(a, Mapping) or a.get("role") != "npc":
            continue
        name = a.get("name") or aid
        goal = quest_text(a.get("goal"))
        if a.get("goal_reached"):
            at = a.get("tick_reached")
            did = f"{name} reached its goal ({goal})" + (f" after {_secs(at, hz)}." if at is not None else ".")
        else:
            did = f"{name} did not reach its goal ({goal})."
        m = measures.get(aid) or {}
        if m.get("ticks_blocking"):
            did += f" It stood in someone's way for {_secs(m['ticks_blocking'], hz)}."
        if m.get("ticks_blocked"):
            did += f" It was blocked for {_secs(m['ticks_blocked'], hz)}."
        if "moves" in m and not m.get("moves"):
            did += " It never moved."
        para("What the NPC did", did)
    if isinstance(outcome, Mapping):
        seconds = float(ticks) / hz if ticks is not None and hz > 0 else None
        para("Why it ended", end_reason_text(outcome.get("reason"), model.end_detail, seconds))
    return out
