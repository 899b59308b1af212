"""Timed objects follow their declared delay distributions, discretised up to whole ticks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from game_server.world import World
from planner.timing.delays import Erlang, LogNormal, Uniform
from scenarios.source import parse_yaml
from scenarios.world_spec import parse_world

HZ = 4

TEXT = """
map:
  rows: |
    #####
    #1DS#
    #CCC#
  legend:
    "#": wall
    "1": {tile: floor, spawn: s1}
    D: {tile: door, region: doorway}
    S: {tile: floor, region: service}
    C: {tile: counter, region: counter}
world:
  tick_hz: 4
  max_ticks: 400
  end_on_goals: false
  objects:
    door:
      kind: door
      cells: doorway
      states: [open, closed]
      timers: [{in: open, on: door_closes, to: closed}, {in: closed, on: door_opens, to: open}]
    shop:
      kind: counter
      cells: counter
      states: [open, closed]
      serves: {region: service, on: serve, while: open}
  seats:
    a1: {role: person, spawn: s1, goal: {served: shop}}
"""

DELAYS = {
    "door_closes": Uniform(1.0, 6.0),
    "door_opens": Erlang(3, 2.0),
    "serve": LogNormal.from_mean_cv(3.0, 0.5),
}


@pytest.fixture(scope="module")
def spec():
    s = parse_world(parse_yaml(TEXT, "timers.yaml"), DELAYS)
    assert s is not None
    return s


def first_close(spec, seed: int) -> tuple[float, int]:
    w = World(spec, seed)
    door = w.objects["door"]
    drawn = door.delay_s
    while door.state == "open":
        w.step({})
    return drawn, w.tick


def test_door_timer_follows_its_distribution(spec):
    drawn, ticks = zip(*(first_close(spec, s) for s in range(400)), strict=True)
    delay = DELAYS["door_closes"]
    assert stats.kstest(np.array(drawn), delay.cdf).pvalue > 0.001
    # the change happens on the first tick at or after the delay
    assert all(t == max(1, math.ceil(d * HZ - 1e-9)) for d, t in zip(drawn, ticks, strict=True))
    # discretised: P(change by tick k) = F(k / hz), within the DKW band
    t = np.array(ticks)
    eps = math.sqrt(math.log(2 / 0.001) / (2 * t.size))
    for k in range(1, 30):
        assert abs((t <= k).mean() - float(delay.cdf(k / HZ))) < eps


def test_reopening_timer_starts_when_the_door_closes(spec):
    gaps = []
    for seed in range(300):
        w = World(spec, seed)
        events = []
        while len([e for e in events if e.type == "object_changed" and e.object == "door"]) < 2:
            events += w.step({})
        ch = [e for e in events if e.type == "object_changed" and e.object == "door"]
        assert (ch[0].to, ch[1].to) == ("closed", "open")
        gaps.append((ch[1].delay_s, ch[1].tick - ch[0].tick))
    drawn = np.array([g[0] for g in gaps])
    assert stats.kstest(drawn, DELAYS["door_opens"].cdf).pvalue > 0.001
    assert all(t == max(1, math.ceil(d * HZ - 1e-9)) for d, t in gaps)


def test_counter_serves_after_its_service_delay(spec):
    waits = []
    for seed in range(300):
        w = World(spec, seed)
        w.step({"a1": "east"})  # through the door (it is open for at least 1 s)
        w.step({"a1": "east"})  # onto the service cell: service starts this tick
        start = w.tick
        served = []
        while not served:
            served = [e for e in w.step({}) if e.type == "served"]
        waits.append((served[0].delay_s, w.tick - start))
    drawn = np.array([d for d, _ in waits])
    assert stats.kstest(drawn, DELAYS["serve"].cdf).pvalue > 0.001
    assert all(t == max(1, math.ceil(d * HZ - 1e-9)) for d, t in waits)
    assert w.agent("a1").reached
