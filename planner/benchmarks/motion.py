"""``glovebox bench motion``: transit planning from home to the approach pose, ours (OMPL RRT-Connect +
shortcutting) against a peer OMPL planner on the same placements in the same run; and whole picks (``run_picks``).

- Transit placements: a catalog object at a uniform position and yaw on the floor (as ``glovebox bench planner``)
  among 0–4 obstacles (cylinders and boxes 4–12 cm across, 10–60 cm tall, clear of the object and the robot base);
  seeded. A placement counts when the grasp planner finds a plan.
- Per planner: success (a path the dense edge check accepts), planning time (ms, the straight-line try included),
  path length (Σ |Δq|, rad) and rest-to-rest duration (s) against the straight joint-space line's; ``direct``: the
  fraction where the straight line was free (no search).
- Picks: the same number of uniform (x, y, yaw) placements of every catalog object, no obstacles, each through
  ``planner.motion.pick_run.run_local_pick`` (what ``glovebox pick --local`` runs). Per object: placements, plans,
  executed (the trajectory ran to its end, held or not), failures by reason, and each Cartesian segment's largest
  TCP distance from its line (mm, ``line_deviations_m``) over the planned trajectories.
"""

from __future__ import annotations

import math
import time

import msgspec
import numpy as np

from msgs.objects import Obstacle
from planner.benchmarks.planning import random_placements
from planner.grasp_planner import plan_grasp
from planner.motion.collision import MotionScene
from planner.motion.pick_motion import PickMotionPlanner, pick_scene
from planner.motion.pick_run import run_local_pick
from planner.motion.time_parameterisation import line_duration_s, load_limits
from planner.motion.trajectory_check import CARTESIAN_SEGMENTS, line_deviations_m
from planner.motion.transit import TransitOptions, path_length_rad, plan_transit
from robots.catalog import default_catalog
from robots.glovebox import GloveboxConfig
from robots.ik_checker import InProcessIKChecker
from robots.robot_state import load_home


class MotionBenchOptions(msgspec.Struct, frozen=True, kw_only=True):
    """``n`` placements with a plan (drawn until that many, at most ``max_draws``), ``seed``, up to
    ``max_obstacles`` obstacles each, ``peer``: the peer OMPL planner (a key of planner.motion.transit.PLANNERS)."""

    n: int = 200
    seed: int = 0
    max_obstacles: int = 4
    peer: str = "rrt"
    max_draws: int = 2000


class PlannerStats(msgspec.Struct, kw_only=True):
    name: str
    n: int
    success: float
    median_ms: float
    p95_ms: float
    path_length_rad: float
    duration_s: float
    straight_length_rad: float
    straight_duration_s: float
    direct: float
    searched_median_ms: float = 0.0
    searched_n: int = 0


class MotionBenchReport(msgspec.Struct, kw_only=True):
    """``planners``: ours first, then the peer. ``placements``: drawn, with a plan."""

    planners: list[PlannerStats]
    placements_drawn: int
    placements_planned: int
    failures: dict[str, list[str]] = {}
    elapsed_s: float = 0.0
    picks: PickBenchReport | None = None

    def table(self) -> str:
        if not self.planners:
            return self.picks.table() if self.picks is not None else ""
        lines = [f"transit from home, {self.placements_planned} placements with a plan ({self.placements_drawn} drawn)",
                 "| planner | n | success | median ms | p95 ms | searched: n, median ms | path rad (straight) "
                 "| duration s (straight) | direct |",
                 "|---|---|---|---|---|---|---|---|---|"]
        for p in self.planners:
            lines.append(f"| {p.name} | {p.n} | {p.success * 100:.1f} % | {p.median_ms:.1f} | {p.p95_ms:.1f} | "
                         f"{p.searched_n}, {p.searched_median_ms:.1f} | {p.path_length_rad:.2f} "
                         f"({p.straight_length_rad:.2f}) | {p.duration_s:.2f} ({p.straight_duration_s:.2f}) | "
                         f"{p.direct * 100:.0f} % |")
        for name, why in self.failures.items():
            for w in why[:5]:
                lines.append(f"{name} failed: {w}")
        if self.picks is not None:
            lines += ["", self.picks.table()]
        return "\n".join(lines)


class PickBenchOptions(msgspec.Struct, frozen=True, kw_only=True):
    """``n`` placements in all, the same number for every catalog object (rounded up), ``seed``."""

    n: int = 300
    seed: int = 0


class ObjectPicks(msgspec.Struct, kw_only=True):
    """One object's picks: ``placements``, ``plans`` (the grasp planner found one), ``executed`` (a motion was
    planned and the kinematic arm ran it to its end), ``failures`` (reason → count; ``no_plan`` is a placement
    without a grasp plan), ``deviation_mm``: per Cartesian segment the largest TCP distance from its line over the
    planned trajectories, ``examples``: a few failures' details."""

    name: str
    placements: int = 0
    plans: int = 0
    executed: int = 0
    failures: dict[str, int] = {}
    deviation_mm: dict[str, float] = {}
    examples: list[str] = []


class PickBenchReport(msgspec.Struct, kw_only=True):
    """Picks by object and ``total``; ``executed_of_plans``: executed / plans over all objects."""

    seed: int
    objects: list[ObjectPicks]
    total: ObjectPicks
    executed_of_plans: float
    elapsed_s: float = 0.0

    def table(self) -> str:
        segs = " | ".join(f"{s} mm" for s in CARTESIAN_SEGMENTS)
        lines = [f"whole picks from home, random (x, y, yaw), seed {self.seed}: {self.total.executed} executed of "
                 f"{self.total.plans} with a plan ({self.executed_of_plans * 100:.1f} %), "
                 f"{self.total.placements} placements",
                 f"| object | placements | plans | executed | failures | {segs} |",
                 "|---|---|---|---|---|" + "---|" * len(CARTESIAN_SEGMENTS)]
        for o in [*self.objects, self.total]:
            failures = ", ".join(f"{k} {v}" for k, v in sorted(o.failures.items())) or "-"
            devs = " | ".join(f"{o.deviation_mm[s]:.3f}" if s in o.deviation_mm else "-" for s in CARTESIAN_SEGMENTS)
            lines.append(f"| {o.name} | {o.placements} | {o.plans} | {o.executed} | {failures} | {devs} |")
        for o in self.objects:
            lines += [f"{o.name}: {e}" for e in o.examples[:3]]
        return "\n".join(lines)


def pick_placements(n: int, seed: int, names: list[str] | None = None, glovebox: GloveboxConfig | None = None
                    ) -> list:
    """``ceil(n / objects)`` seeded random placements (uniform x, y on the floor, uniform yaw) of each catalog
    object (or of ``names``), object by object."""
    names = names or default_catalog().names
    per = max(1, math.ceil(n / len(names)))
    out = []
    for i, name in enumerate(names):
        out += random_placements(per, seed=seed * 1000 + i, glovebox=glovebox, names=[name])
    return out


def _add_pick(stats: ObjectPicks, pick, max_examples: int = 5) -> None:
    stats.placements += 1
    stats.plans += int(pick.plan.success)
    executed = pick.result is not None and pick.result.success
    stats.executed += int(executed)
    if pick.plan.success and not executed:
        stats.failures[pick.reason] = stats.failures.get(pick.reason, 0) + 1
        if len(stats.examples) < max_examples:
            o = pick.plan.detected
            where = f"({o.position[0]:.4f}, {o.position[1]:.4f}, yaw {o.yaw_deg:.2f}°)" if o is not None else ""
            stats.examples.append(f"{where} {pick.reason}: {pick.detail}")
    elif not pick.plan.success:
        stats.failures["no_plan"] = stats.failures.get("no_plan", 0) + 1
    if pick.trajectory is not None:
        for name, d in line_deviations_m(pick.trajectory).items():
            stats.deviation_mm[name] = max(stats.deviation_mm.get(name, 0.0), d * 1e3)


def run_picks(options: PickBenchOptions = PickBenchOptions(), progress: bool = True,
              names: list[str] | None = None) -> PickBenchReport:
    """Whole picks on random placements of every catalog object (module docstring), in one process: one IK checker
    and one motion planner for all (what ``run_local_pick`` would build per call)."""
    t0 = time.perf_counter()
    checker = InProcessIKChecker()
    planner = PickMotionPlanner(world=checker.world, solver=checker.solver)
    requests = pick_placements(options.n, options.seed, names, checker.glovebox)
    by_object: dict[str, ObjectPicks] = {}
    total = ObjectPicks(name="all")
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(requests), desc="bench motion picks", unit="pick")
    for request in requests:
        pick = run_local_pick(request, checker=checker, planner=planner)
        name = request.object.label
        _add_pick(by_object.setdefault(name, ObjectPicks(name=name)), pick)
        _add_pick(total, pick, max_examples=0)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return PickBenchReport(seed=options.seed, objects=list(by_object.values()), total=total,
                           executed_of_plans=total.executed / max(total.plans, 1),
                           elapsed_s=time.perf_counter() - t0)


def random_obstacles(rng: np.random.Generator, k: int, avoid_xy: tuple[float, float], glovebox: GloveboxConfig
                     ) -> list[Obstacle]:
    """``k`` upright cylinders and boxes on the floor, 15 cm clear of ``avoid_xy`` and out of the robot base."""
    lo, hi = glovebox.interior_min, glovebox.interior_max
    out = []
    while len(out) < k:
        x, y = float(rng.uniform(lo[0] + 0.07, hi[0] - 0.07)), float(rng.uniform(lo[1] + 0.07, hi[1] - 0.07))
        if math.hypot(x - avoid_xy[0], y - avoid_xy[1]) < 0.15 + 0.06 or math.hypot(x, y) < 0.2:
            continue
        height = float(rng.uniform(0.10, 0.60))
        if rng.uniform() < 0.5:
            out.append(Obstacle(name=f"obstacle_{len(out)}", shape="cylinder", position=(x, y, 0.0),
                                radius=float(rng.uniform(0.02, 0.06)), height=height))
        else:
            size = (float(rng.uniform(0.04, 0.12)), float(rng.uniform(0.04, 0.12)), height)
            out.append(Obstacle(name=f"obstacle_{len(out)}", shape="box", position=(x, y, 0.0),
                                yaw_rad=float(rng.uniform(0, math.pi)), dimensions=size))
    return out


def _stats(name: str, rows: list[dict], limits) -> PlannerStats:
    ok = [r for r in rows if r["ok"]]
    ms = np.array([r["ms"] for r in rows]) if rows else np.zeros(1)
    searched = [r["ms"] for r in rows if not r["direct"]]
    return PlannerStats(
        name=name, n=len(rows), success=len(ok) / max(len(rows), 1), median_ms=float(np.median(ms)),
        p95_ms=float(np.percentile(ms, 95)),
        path_length_rad=float(np.mean([r["length"] for r in ok])) if ok else 0.0,
        duration_s=float(np.mean([r["duration"] for r in ok])) if ok else 0.0,
        straight_length_rad=float(np.mean([r["straight_length"] for r in ok])) if ok else 0.0,
        straight_duration_s=float(np.mean([r["straight_duration"] for r in ok])) if ok else 0.0,
        direct=float(np.mean([r["direct"] for r in rows])) if rows else 0.0,
        searched_median_ms=float(np.median(searched)) if searched else 0.0, searched_n=len(searched))


def run(options: MotionBenchOptions = MotionBenchOptions(), progress: bool = True) -> MotionBenchReport:
    """Run the benchmark (module docstring)."""
    t0 = time.perf_counter()
    checker = InProcessIKChecker()
    glovebox = checker.glovebox
    limits = load_limits()
    home = np.array(load_home().q)
    rng = np.random.default_rng(options.seed)
    requests = random_placements(options.max_draws, seed=options.seed, glovebox=glovebox)
    names = ["rrt_connect", options.peer]
    rows: dict[str, list[dict]] = {name: [] for name in names}
    failures: dict[str, list[str]] = {name: [] for name in names}
    drawn = planned = 0
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=options.n, desc="bench motion", unit="placement")
    for request in requests:
        if planned >= options.n:
            break
        drawn += 1
        k = int(rng.integers(0, options.max_obstacles + 1))
        obstacles = random_obstacles(rng, k, request.object.position[:2], glovebox)
        request = msgspec.structs.replace(request, obstacles=obstacles)
        plan = plan_grasp(request, checker)
        if not plan.success:
            continue
        planned += 1
        motion_obstacles, target, parts = pick_scene(plan, obstacles)
        q_goal = np.array(plan.q_approach)
        for name in names:
            scene = MotionScene(checker.world, plan.mode, motion_obstacles, target, parts)
            t = time.perf_counter()
            result = plan_transit(scene, home, q_goal, TransitOptions(planner=name, seed=1), checker.solver)
            ms = (time.perf_counter() - t) * 1e3
            row = {"ok": result.ok, "ms": ms, "direct": result.direct,
                   "straight_length": path_length_rad(np.array([home, q_goal])),
                   "straight_duration": line_duration_s(home, q_goal, limits)}
            if result.ok:
                path = np.array(result.path)
                row["length"] = path_length_rad(path)
                row["duration"] = sum(line_duration_s(a, b, limits) for a, b in zip(path[:-1], path[1:], strict=True))
            else:
                failures[name].append(f"{plan.object} at {request.object.position[:2]}, {k} obstacles: "
                                      f"{result.detail}")
            rows[name].append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return MotionBenchReport(planners=[_stats(name, rows[name], limits) for name in names], placements_drawn=drawn,
                             placements_planned=planned, failures={k: v for k, v in failures.items() if v},
                             elapsed_s=time.perf_counter() - t0)


if __name__ == "__main__":  # pragma: no cover - ``glovebox bench motion`` comes with the node phase
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 200
    report = run(MotionBenchOptions(n=n))
    print(report.table())
    if "--json" in sys.argv:
        print(msgspec.json.encode(report).decode())
