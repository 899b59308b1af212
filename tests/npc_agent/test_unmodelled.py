"""No belief collapse: with the unmodelled-delay component a late person does not lock the NPC onto a wrong intent."""

from __future__ import annotations

import dataclasses

from npc_agent.arena import ArenaConfig, run_arena
from npc_agent.controller import prepare
from scenarios.loader import load_scenario


def _collapsed(records) -> int:
    """Episodes in which the model's posterior on the passenger's true intention fell below 1e-3."""
    return sum(min(r["tracking"]["player_0"]["model"]["p_true"]) < 1e-3 for r in records)


def test_a_hesitant_passenger_locks_the_authored_model_but_not_the_unmodelled_one(npc_cache, plan_options):
    sc = load_scenario("elevator", {"noise": "0.1"})
    cfg = ArenaConfig(scenario="elevator", npcs=("pogsmdp",), players="hesitant", episodes=30, seed=3, keep_series=True)
    out = {}
    for w in (0.0, 0.05):
        plan = prepare("pogsmdp", sc, dataclasses.replace(plan_options, unmodelled=w), cache=npc_cache, quiet=True)
        recs = run_arena(cfg, scenario=sc, plans={"pogsmdp": plan}, progress=False)
        out[w] = [r for r in recs if r["intentions"]["player_0"] == "exit"]
        assert plan.report["states"] > 0
    # the hesitant passenger waits up to 8 s by the door, the authored model says at most 4 s:
    # the authored NPC concludes "stay" and never recovers; with the component it keeps "exit" possible
    assert _collapsed(out[0.0]) >= 5
    assert _collapsed(out[0.05]) == 0
    assert sum(r["resyncs"] for r in out[0.05]) <= sum(r["resyncs"] for r in out[0.0])
