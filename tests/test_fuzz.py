"""Generated malformed models, libraries, instance files, replies and arguments thrown at
every loader and command. Each is either accepted or refused with a typed error; through the
command line, a refusal is exit status 2 with one message and no traceback.

Hypothesis examples are kept few (``FUZZ``) so the default suite stays fast; the named hostile
cases are pinned with ``@example`` and in ``test_hostile_files.py`` / ``test_sweep_faults.py``.
Heavy work (learning, sweeps, rollouts) is replaced by a stub that stops the command once its
arguments were accepted, so every generated command line costs milliseconds.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import tempfile
from collections.abc import Iterator
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

# Imported here, before any stub is patched in: a module first imported while the stubs are in
# place would bind them for the rest of the test session (``from ... import learn_policy``).
import twolip.experiments.drive
import twolip.experiments.main_job
import twolip.experiments.methods
import twolip.experiments.sweep
import twolip.induction.loop  # noqa: F401
from twolip.cli import main
from twolip.errors import TwolipError
from twolip.features.library import FeatureLibrary
from twolip.games import load_instances
from twolip.induction.replies import ReplyError, read_reply
from twolip.pipeline import LearnSettings
from twolip.pipeline import learn_policy as _real_learn
from twolip.policy.learned import LearnedPolicy

FUZZ = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
    derandomize=True,  # the same examples every run: a failure is reproducible
    database=None,
)


def _nested(depth: int) -> Any:
    value: Any = []
    for _ in range(depth):
        value = [value]
    return value


HOSTILE: list[Any] = [
    None,
    True,
    False,
    0,
    -1,
    10**30,
    10**400,
    float("nan"),
    float("inf"),
    float("-inf"),
    "",
    "\ud800",
    "\x1b[2J",
    "x" * 100_000,
    [],
    {},
    _nested(70),
    "def f(s, a):\n    return " + "not " * 4000 + "True\n",
    "def f(s, a):\n    return " + "-" * 15000 + "1\n",
    "at_action_cell(nonsense(",
    "def f(s, a):\n    return True\x00\n",
]

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.floats()
    | st.text(max_size=30)
    | st.sampled_from(HOSTILE),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


class _AcceptedError(BaseException):  # not caught by the CLI's bug handler
    """Raised by the stubs: the command accepted its arguments and would now do real work."""


@pytest.fixture(autouse=True)
def _no_heavy_work(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    def stop(*args: Any, **kwargs: Any) -> Any:
        raise _AcceptedError

    # generated command lines name relative outputs (--out guided): they land in tmp_path,
    # never in the directory the tests were started from
    monkeypatch.chdir(tmp_path)

    for target in (
        "twolip.pipeline.learn_policy",
        "twolip.experiments.main_job.run_main_job",
        "twolip.experiments.sweep.run_sweep",
        "twolip.experiments.drive.run_sweep",  # the command line's sweep driver
        "twolip.experiments.methods.run_unit",
        "twolip.features.featurize.featurize",
        "twolip.evaluation.evaluate",
    ):
        monkeypatch.setattr(target, stop)


def _run(argv: list[str]) -> tuple[int | str, str]:
    """(exit status or "accepted", stderr) of one command line, in this process."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code: int | str = main(argv)
        except SystemExit as exc:  # argparse's own refusal
            code = int(exc.code) if isinstance(exc.code, int) else 2
        except _AcceptedError:
            code = "accepted"
    return code, err.getvalue()


def _assert_clean(code: int | str, err: str) -> None:
    assert "Traceback" not in err
    if code == 2:
        lines = [line for line in err.splitlines() if line.strip()]
        message = [line for line in lines if "error:" in line]
        assert len(message) == 1, err
    else:
        assert code in (0, "accepted"), (code, err)


@contextlib.contextmanager
def _file(text: str) -> Iterator[Path]:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "input.json"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        yield path


def _dumps(value: Any) -> str:
    return json.dumps(value, allow_nan=True)


# ------------------------------------------------------------------------------ documents
@cache
def _model_json() -> str:
    """A real learned model (learned with the functions bound at import, before any stub)."""
    settings = LearnSettings(proposer="dsl", programs=40)
    return json.dumps(_real_learn("TwoPileNim", [0], settings).policy.to_json())


def _paths(doc: Any, at: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [at]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out.extend(_paths(v, (*at, k)))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:6]):
            out.extend(_paths(v, (*at, i)))
    return out


@st.composite
def mutated(draw: st.DrawFn, base: Any) -> Any:
    """``base`` with one to three places replaced by generated or hostile values, or deleted."""
    doc = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        value = copy.deepcopy(draw(json_values))  # never alias (and then mutate) HOSTILE
        if not path:
            doc = value
            continue
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()) and isinstance(parent, dict):
            parent.pop(path[-1], None)
        else:
            parent[path[-1]] = value
    return doc


def _mutated_model() -> Any:
    return mutated(json.loads(_model_json()))


@FUZZ
@given(data=st.data())
def test_fuzz_models(data: st.DataObject) -> None:
    doc = data.draw(_mutated_model())
    with _file(_dumps(doc)) as path:
        try:
            policy = LearnedPolicy.load(path)
        except TwolipError:
            pass
        else:
            policy.explain()  # what loads can be shown
            assert all(math.isfinite(w) and w >= 0 for w in policy.weights)
        _assert_clean(*_run(["show", str(path)]))
        _assert_clean(*_run(["evaluate", str(path), "--json"]))
        _assert_clean(*_run(["features", "export", str(path), "-o", str(path) + ".lib"]))


@FUZZ
@given(text=st.text(max_size=200) | st.sampled_from(["[" * 100_000, "{" * 50_000, "\x00", "{}"]))
@example(text="[" * 100_000 + "]" * 100_000)
def test_fuzz_file_text(text: str) -> None:
    """Arbitrary text as a model, a library and an instance file."""
    with _file(text) as path:
        for argv in (
            ["show", str(path)],
            ["features", "check", str(path), "--task", "TwoPileNim"],
        ):
            _assert_clean(*_run(argv))
        with pytest.raises(TwolipError):
            load_instances(path)


feature_items = st.fixed_dictionaries(
    {},
    optional={
        "id": json_values,
        "name": json_values,
        "source": json_values | st.sampled_from(HOSTILE),
        "kind": st.sampled_from(["dsl", "source", "other"]) | json_values,
        "log_prior": json_values,
        "description": json_values,
    },
)


@FUZZ
@given(items=st.lists(feature_items | json_values, max_size=4))
@example(items=[{"id": "a", "source": HOSTILE[-2]}, {"id": "b", "source": "\ud800"}])
def test_fuzz_libraries(items: list[Any]) -> None:
    with _file(_dumps({"features": items})) as path:
        with contextlib.suppress(TwolipError):
            FeatureLibrary.load(path)
        _assert_clean(*_run(["features", "check", str(path), "--task", "TwoPileNim"]))


@cache
def _instance_doc() -> Any:
    from twolip.games import get_game

    game = get_game("TwoPileNim")
    grids = [game.canonical_instances()[i].tolist() for i in (0, 1)]
    return {"task": "TwoPileNim", "instances": [{"id": i, "grid": g} for i, g in enumerate(grids)]}


@FUZZ
@given(data=st.data())
def test_fuzz_instance_files(data: st.DataObject) -> None:
    doc = data.draw(mutated(_instance_doc()))
    with _file(_dumps(doc)) as path:
        with contextlib.suppress(TwolipError):
            load_instances(path)
        with _file(_model_json()) as model:
            _assert_clean(*_run(["evaluate", str(model), "--instances", str(path)]))


reply_docs = st.fixed_dictionaries({"features": st.lists(feature_items | json_values, max_size=3)})


@FUZZ
@given(
    reply=st.text(max_size=300)
    | reply_docs.map(_dumps)
    | json_values.map(_dumps)
    | st.sampled_from(["", "[" * 100_000, '{"features": ' + "[" * 50_000])
)
@example(
    reply='{"features": [{"id": "a", "name": "a", "source": "def f(s, a):\\n    return not not True"}]}'
)
def test_fuzz_replies(reply: str) -> None:
    try:
        read = read_reply(reply, ["empty", "token"], origin="initial", id_prefix="f")
    except ReplyError:
        return
    for p in read.proposals:
        assert isinstance(p.feature.source, str) and len(p.feature.name) <= 200


FLAGS = [
    "--demos", "--num-demos", "--seed", "--proposer", "--features", "--programs", "--rounds",
    "--queries", "--strategies", "--particles", "--workers", "--out", "--jobs", "--methods",
    "--tasks", "--seeds", "--generated", "--split", "--instances", "--horizon", "--top",
    "--llm-timeout", "--llm-retries", "--llm-total-timeout", "--max-requests", "--task",
    "--retry-errors", "--offline", "--map", "--json", "--unit-timeout", "--scale",
]  # fmt: skip
VALUES = [
    "0", "1", "-1", "11", "0,0", "0,,1", "10**30", "99999999999", "nan", "inf", "", "x",
    "TwoPileNim", "no-such-method", "dsl:0", "fcn", "/dev/zero", "/proc/x", ".",
    "guided", "llm", "dsl", "split,nope", "\x1b[2J", "1e400",
]  # fmt: skip
COMMANDS = [
    ["learn", "TwoPileNim"], ["run"], ["curves"], ["ablate"], ["transfer"], ["show"],
    ["evaluate"], ["features", "check"], ["features", "export"], ["unit"],
]  # fmt: skip


@FUZZ
@given(
    command=st.sampled_from(COMMANDS),
    rest=st.lists(st.sampled_from(FLAGS) | st.sampled_from(VALUES), max_size=6),
)
@example(command=["curves"], rest=["--methods", "no-such-method", "--out", "x"])
@example(command=["curves"], rest=["--num-demos", "0", "--out", "x"])
@example(command=["curves"], rest=["--num-demos", "11", "--out", "x"])
@example(command=["curves"], rest=["--num-demos", "0,0", "--out", "x"])
@example(command=["curves"], rest=["--num-demos", "0,,1", "--out", "x"])
@example(command=["unit"], rest=["[" * 100_000])
@example(
    command=["unit"], rest=['{"task": "TwoPileNim", "method": "fcn", "num_demos": 0, "seed": 0}']
)
def test_fuzz_command_lines(command: list[str], rest: list[str], tmp_path: Path) -> None:
    argv = [*command, *rest]
    if command[0] in ("curves", "ablate", "transfer") and "--out" not in rest:
        argv += ["--out", str(tmp_path / "sweep")]
    _assert_clean(*_run(argv))


_UNIT_BOUNDS = ("seed", "gen_seed", "num_demos", "generated", "horizon")


@FUZZ
@given(
    name=st.sampled_from(_UNIT_BOUNDS),
    value=st.one_of(
        st.integers(min_value=-(2**70), max_value=2**70),
        st.sampled_from([0, 1, 10, 11, 2**32 - 1, 2**32, 2**63, 100_000, 100_001]),
    ),
)
def test_fuzz_every_door_takes_the_same_counts(name: str, value: int) -> None:
    """The bounds table decides, whichever door a count comes in by: an argparse type, a
    unit's JSON, a record, the Python dataclass; each refusal is worded by the table."""
    import argparse

    from twolip.bounds import BOUNDS, argparse_type
    from twolip.errors import InvalidSettingsError, UnitError
    from twolip.experiments.unit import Unit

    bound = BOUNDS[name]
    unit = {"task": "TwoPileNim", "method": "fcn", "num_demos": 1, "seed": 0, name: value}
    said = {
        "cli": _refusal(lambda: argparse_type(name)(str(value)), argparse.ArgumentTypeError),
        "json": _refusal(lambda: Unit.from_json(unit), UnitError),
        "python": _refusal(lambda: Unit(**unit), InvalidSettingsError),
    }
    if bound.accepts(value):
        assert said == {"cli": None, "json": None, "python": None}
    else:
        assert said["cli"] == bound.message(name, value)
        assert bound.message(f"unit field {name!r}", value) in str(said["json"])
        assert bound.message(name, value) in str(said["python"])


def _refusal(call: Any, error: type[Exception]) -> str | None:
    """The message ``call`` is refused with (an ``error``), or None when it is accepted."""
    try:
        call()
    except error as exc:
        return str(exc)
    return None
