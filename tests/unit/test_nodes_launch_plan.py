"""The supervisor's one typed input, ``LaunchPlan`` (nodes/runtime/launch_plan.py), and what a node takes from the
command line by what it declares: ``--record`` goes to every node whose PARAMS declare ``RECORD_PATH_PARAM``,
whatever its module is called."""

from __future__ import annotations

import io
import sys
import textwrap
from pathlib import Path

import pytest

from msgs.errors import GloveboxError
from nodes.runtime.launch_plan import LaunchPlan
from nodes.runtime.pipeline_file import default_pipeline_path, load_pipeline, parse_pipeline
from nodes.runtime.supervisor import Supervisor

CUSTOM_RECORDER = '''
from typing import ClassVar

from nodes.runtime.params import NodeParams


class TapeParams(NodeParams):
    RECORD_PATH_PARAM: ClassVar[str] = "tape"
    tape: str = ""
    reels: int = 1


PARAMS = TapeParams
'''


@pytest.fixture
def tape_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> str:
    """A recorder module of a user's own, importable for the test (its params field is ``tape``)."""
    (tmp_path / "tape_recorder_for_test.py").write_text(textwrap.dedent(CUSTOM_RECORDER))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "tape_recorder_for_test"
    sys.modules.pop("tape_recorder_for_test", None)


def _quiet(**choices) -> dict:
    return dict(out=io.StringIO(), err=io.StringIO(), **choices)


def test_a_recorder_is_found_by_what_its_params_declare_not_by_its_module_name(tmp_path, tape_module):
    spec = parse_pipeline({"nodes": {"ik": {"module": "nodes.ik_node"},
                                     "tape": {"module": tape_module, "enabled": False, "params": {"reels": 2}}}},
                          tmp_path / "p.toml")
    plan = LaunchPlan(pipeline=spec, pipeline_path=tmp_path / "p.toml", record="run.mcap", **_quiet())
    supervisor = Supervisor(plan)
    assert supervisor.recorders == ["tape"]
    assert supervisor.nodes["tape"].state == "waiting"  # enabled by --record
    assert supervisor.nodes["tape"].params == {"tape": str(Path("run.mcap").resolve())}
    assert "tape" not in supervisor.nodes["ik"].params
    # without --record it stays as the file has it
    assert Supervisor(LaunchPlan(pipeline=spec, pipeline_path=tmp_path / "p.toml", **_quiet())).nodes[
        "tape"].state == "disabled"


def test_record_without_a_node_that_declares_the_recorder_role_is_refused(tmp_path):
    spec = parse_pipeline({"nodes": {"ik": {"module": "nodes.ik_node"}}}, tmp_path / "p.toml")
    with pytest.raises(GloveboxError, match="--record needs a recorder node"):
        Supervisor(LaunchPlan(pipeline=spec, pipeline_path=tmp_path / "p.toml", record="x.mcap", **_quiet()))


def test_the_plan_and_the_keyword_form_make_the_same_supervisor(tmp_path):
    record = str(tmp_path / "r.mcap")
    choices = dict(frames=5, record=record, overrides={"camera": {"sim.seed": 3}}, approval="operator",
                   enable=["console"], only=["camera", "recorder", "console"])
    by_plan = Supervisor(LaunchPlan.load(default_pipeline_path(), sets=["camera.sim.seed=3"],
                                         **_quiet(**{k: v for k, v in choices.items() if k != "overrides"})))
    by_words = Supervisor(load_pipeline(), default_pipeline_path(), **_quiet(**choices))
    for sup in (by_plan, by_words):
        assert {n: (m.state, m.params) for n, m in sup.nodes.items()} == {
            n: (m.state, m.params) for n, m in by_words.nodes.items()}
    assert by_plan.nodes["camera"].params == {"sim.seed": 3, "frames": 5}
    assert by_plan.nodes["planner"].state == "disabled" and by_plan.nodes["console"].state == "waiting"
    assert by_plan.approval == "operator" and by_plan.nodes["executor"].params["approval"] == "operator"


def test_a_plan_refuses_bad_counts_and_the_supervisor_takes_it_alone(tmp_path):
    with pytest.raises(GloveboxError, match="--frames must be a positive number"):
        LaunchPlan.load(None, frames=0)
    with pytest.raises(GloveboxError, match="--duration must be a positive number"):
        LaunchPlan(pipeline=load_pipeline(), pipeline_path=default_pipeline_path(), duration_s=-1.0)
    with pytest.raises(TypeError, match="unexpected keyword"):
        LaunchPlan(pipeline=load_pipeline(), pipeline_path=default_pipeline_path(), fames=3)
    plan = LaunchPlan.load(None, **_quiet())
    with pytest.raises(TypeError, match="takes a LaunchPlan alone"):
        Supervisor(plan, frames=3)
