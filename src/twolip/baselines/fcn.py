"""The FCN baseline (paper Section 4.2): behavioural cloning with a fully convolutional network.

Eight 3x3 convolutions (stride 1, padding 1) with a ReLU between consecutive ones map the one-hot
token channels of a state to one logit per cell; the softmax over the cells is the policy, and it
is trained on the demonstrated states by the cross-entropy of the expert's click. Having no dense
layer, the same weights act on grids of any size.

Off the grid is zeros in every channel (the convolutions' own zero padding, no "off-board"
channel). Every real cell's one-hot channels sum to 1, so an all-zero neighbour already tells the
first convolution "border", on any grid size; an off-board indicator would be the sum of the token
channels, which that convolution can already compute, so it would add nothing. Training batches
hold states of one shape each, so each state's softmax runs over exactly its own cells and no
padding ever enters a batch.

Training budget: AdamW for at most ``steps`` gradient steps (one step per shape group and epoch
by default), stopping early once the training cross-entropy is below ``stop_loss`` (0.01 nats per
state, i.e. the expert's cell gets ~99% of the probability). On one CPU thread, 10 TwoPileNim,
CheckmateTactic or StopTheFall demonstrations fit exactly in 1-5 s; Chase and ReachForTheStar
(~170 states each, not fitted within the budget) use all of it, ~15-20 s. ``channels=16`` costs
about 2.5x less there; lower it or ``steps`` for cheaper sweeps.

PyTorch is an optional extra: this module imports without it, and using :class:`FCNPolicy`
without it raises an :class:`ImportError` that says ``pip install 'twolip[fcn]'``.
"""

from __future__ import annotations

import base64
import math
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from twolip.data import Demonstration
from twolip.errors import InvalidGridError, InvalidSettingsError, ModelFileError
from twolip.games import Action
from twolip.settings_checks import check_integer

if TYPE_CHECKING:
    import torch

FORMAT = "twolip-fcn"
_ACT_CACHE_SIZE = 4096
FORMAT_VERSION = 1
INSTALL_HINT = "pip install 'twolip[fcn]'"


def _torch() -> Any:
    """The torch module, or an ImportError that says how to install it."""
    try:
        import torch
    except ImportError as exc:
        raise ImportError(
            f"the FCN baseline needs PyTorch, which is not installed; install it with {INSTALL_HINT}"
        ) from exc
    return torch


@dataclass
class FCNSettings:
    """Architecture and training budget of :class:`FCNPolicy`."""

    channels: int = 32
    """Width of every hidden layer. The paper does not give it; 32 fits 10 demonstrations of
    TwoPileNim and CheckmateTactic exactly, and halving it halves the cost on large grids."""
    layers: int = 8
    """Convolutions in all: in -> channels, ``layers - 2`` x channels -> channels, -> 1 logit."""
    steps: int = 200
    """Most gradient steps: the compute budget, whatever the number of demonstrations."""
    learning_rate: float = 3e-3
    """AdamW's step size; 1e-3 fits more slowly within the budget, 1e-2 sometimes overshoots."""
    weight_decay: float = 0.0
    """AdamW's decoupled weight decay."""
    batch_size: int | None = None
    """Most states per gradient step, always of one shape; None is all states of a shape."""
    stop_loss: float = 0.01
    """Stop once the mean training cross-entropy (nats per state) after an epoch is below this."""
    seed: int = 0
    """Seeds the weights and the batch order (through torch Generators, not the global RNG)."""
    threads: int = 1
    """torch threads while fitting and acting; 1 keeps many runs in parallel processes cheap."""

    def __post_init__(self) -> None:
        for name in ("channels", "layers", "steps", "threads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidSettingsError(
                    f"FCNSettings.{name} must be a positive integer, got {value!r}"
                )
        if self.batch_size is not None and (
            isinstance(self.batch_size, bool)
            or not isinstance(self.batch_size, int)
            or self.batch_size < 1
        ):
            raise InvalidSettingsError(
                f"FCNSettings.batch_size must be a positive integer or None, got {self.batch_size!r}"
            )
        for name in ("learning_rate", "weight_decay", "stop_loss"):
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise InvalidSettingsError(
                    f"FCNSettings.{name} must be a finite number >= 0, got {value!r}"
                )
        if self.learning_rate <= 0:
            raise InvalidSettingsError(
                f"FCNSettings.learning_rate must be > 0, got {self.learning_rate!r}"
            )
        # torch seeds a Generator with a 64-bit integer: a larger one would fail only in fit
        check_integer("FCNSettings.seed", self.seed, 0, maximum=2**63 - 1)


class FCNPolicy:
    """Behavioural cloning with a fully convolutional network over one-hot token channels.

    ``FCNPolicy(game.tokens, settings).fit(demos)`` trains; ``act`` is then an
    :data:`twolip.evaluation.ActFn`.
    """

    def __init__(self, tokens: Sequence[str], settings: FCNSettings | None = None) -> None:
        _torch()
        self.tokens: tuple[str, ...] = tuple(tokens)
        if not self.tokens:
            raise InvalidSettingsError("FCNPolicy needs the game's tokens, got none")
        self.settings = settings if settings is not None else FCNSettings()
        self.net: torch.nn.Sequential | None = None
        self.training_seconds: float = 0.0
        self.final_loss: float = math.nan
        self.steps_run: int = 0
        self.num_states: int = 0
        self._best_cache: dict[tuple[tuple[int, ...], bytes], npt.NDArray[np.intp]] = {}

    # ------------------------------------------------------------------ network
    def _build(self) -> torch.nn.Sequential:
        """The conv stack, initialised from ``settings.seed`` without touching torch's global RNG."""
        th = _torch()
        s = self.settings
        widths = [len(self.tokens)] + [s.channels] * (s.layers - 1) + [1]
        modules: list[Any] = []
        for i in range(s.layers):
            if i > 0:
                modules.append(th.nn.ReLU())
            modules.append(
                th.nn.Conv2d(
                    widths[i], widths[i + 1], kernel_size=3, stride=1, padding=1, device="meta"
                )
            )
        net = th.nn.Sequential(*modules).to_empty(device="cpu")
        gen = th.Generator().manual_seed(s.seed)
        for m in net:
            if isinstance(m, th.nn.Conv2d):
                th.nn.init.kaiming_normal_(m.weight, nonlinearity="relu", generator=gen)
                th.nn.init.zeros_(m.bias)
        return net

    def _forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, C, H, W) one-hot -> (B, H, W) logits."""
        if self.net is None:
            raise RuntimeError("FCNPolicy: call fit(demos) (or from_json) before using the policy")
        out: torch.Tensor = self.net(x)[:, 0]
        return out

    def _one_hot(self, codes: npt.NDArray[Any]) -> npt.NDArray[np.float32]:
        """(H, W) codes -> (C, H, W) float32 one-hot, checking the codes against the tokens."""
        arr = np.asarray(codes)
        if arr.ndim != 2 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
            raise InvalidGridError(
                f"FCNPolicy: expected a non-empty 2-D integer code grid, got {arr.dtype} "
                f"array of shape {arr.shape}"
            )
        if arr.min() < 0 or arr.max() >= len(self.tokens):
            raise InvalidGridError(
                f"FCNPolicy: codes must index the {len(self.tokens)} tokens "
                f"(0..{len(self.tokens) - 1}), got values {int(arr.min())}..{int(arr.max())}"
            )
        onehot = np.zeros((len(self.tokens), *arr.shape), dtype=np.float32)
        np.put_along_axis(onehot, arr[None].astype(np.intp), 1.0, axis=0)
        return onehot

    @contextmanager
    def _torch_settings(self) -> Iterator[Any]:
        """Our thread count and deterministic kernels while inside; the caller's afterwards."""
        th = _torch()
        threads = th.get_num_threads()
        deterministic = th.are_deterministic_algorithms_enabled()
        th.set_num_threads(self.settings.threads)
        th.use_deterministic_algorithms(True)
        try:
            yield th
        finally:
            th.use_deterministic_algorithms(deterministic)
            th.set_num_threads(threads)

    # ------------------------------------------------------------------ training
    def fit(self, demos: Sequence[Demonstration]) -> FCNPolicy:
        """Train on every (state, expert click) of ``demos``; deterministic given the settings."""
        states: list[npt.NDArray[Any]] = []
        targets: list[Action] = []
        for demo in demos:
            if len(demo.states) != len(demo.actions):
                raise InvalidSettingsError(
                    f"demonstration {demo.instance_id}: {len(demo.states)} states but "
                    f"{len(demo.actions)} actions; expected one action per state"
                )
            states.extend(demo.states)
            targets.extend(demo.actions)
        if not states:
            raise InvalidSettingsError("no demonstrated states: the demonstrations are empty")
        for codes, (r, c) in zip(states, targets, strict=True):
            if not (0 <= r < codes.shape[0] and 0 <= c < codes.shape[1]):
                raise InvalidSettingsError(
                    f"expert click {(r, c)} is off its {codes.shape[0]}x{codes.shape[1]} state"
                )
        by_shape: dict[tuple[int, int], list[int]] = {}
        for i, codes in enumerate(states):
            by_shape.setdefault((codes.shape[0], codes.shape[1]), []).append(i)
        n = len(states)
        s = self.settings
        start = time.perf_counter()
        with self._torch_settings() as th:
            groups = []
            for (_, w), members in sorted(by_shape.items()):
                x = th.from_numpy(np.stack([self._one_hot(states[i]) for i in members]))
                flat = [targets[i][0] * w + targets[i][1] for i in members]
                groups.append((x, th.tensor(flat, dtype=th.int64)))
            self.net = self._build()
            self._best_cache.clear()
            optimizer = th.optim.AdamW(
                self.net.parameters(), lr=s.learning_rate, weight_decay=s.weight_decay
            )
            gen = th.Generator().manual_seed(s.seed)
            self.steps_run = 0
            while self.steps_run < s.steps:
                epoch = self._epoch_batches(groups, gen)
                total = 0.0
                for g, idx in epoch[: s.steps - self.steps_run]:
                    x, y = groups[g]
                    loss = self._loss(x[idx], y[idx])
                    optimizer.zero_grad(set_to_none=True)
                    loss.backward()
                    optimizer.step()
                    total += float(loss.detach()) * len(idx)
                self.steps_run += min(len(epoch), s.steps - self.steps_run)
                # An epoch's losses come from weights it has since moved on from, so confirm
                # on the final weights before stopping (a step can overshoot).
                if total / n < s.stop_loss and self._dataset_loss(groups, n) < s.stop_loss:
                    break
            self.final_loss = self._dataset_loss(groups, n)
        self.training_seconds = time.perf_counter() - start
        self.num_states = n
        return self

    def _epoch_batches(
        self, groups: list[tuple[torch.Tensor, torch.Tensor]], gen: torch.Generator
    ) -> list[tuple[int, torch.Tensor]]:
        """One pass over the states: same-shape batches, shuffled within and across shapes."""
        th = _torch()
        size = self.settings.batch_size
        batches: list[tuple[int, torch.Tensor]] = []
        for g, (x, _) in enumerate(groups):
            order = th.randperm(len(x), generator=gen)
            step = len(x) if size is None else size
            batches.extend((g, order[lo : lo + step]) for lo in range(0, len(x), step))
        shuffle = th.randperm(len(batches), generator=gen).tolist()
        return [batches[i] for i in shuffle]

    def _loss(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Mean cross-entropy of the expert's cells ``y`` (flat indices) under the cell softmax."""
        logits = self._forward(x).reshape(len(x), -1)
        loss: torch.Tensor = _torch().nn.functional.cross_entropy(logits, y)
        return loss

    def _dataset_loss(self, groups: list[tuple[torch.Tensor, torch.Tensor]], n: int) -> float:
        """Mean cross-entropy over every training state with the current weights."""
        with _torch().no_grad():
            return sum(float(self._loss(x, y)) * len(x) for x, y in groups) / n

    # ------------------------------------------------------------------ acting
    def logits(self, codes: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
        """One logit per cell of ``codes`` (H, W); the policy is their softmax."""
        x_np = self._one_hot(codes)
        with self._torch_settings() as th, th.inference_mode():
            out = self._forward(th.from_numpy(x_np)[None])[0]
            result: npt.NDArray[np.float64] = out.numpy().astype(np.float64)
        return result

    def act(self, codes: npt.NDArray[Any], rng: np.random.Generator) -> Action:
        """The cell of highest logit; exact ties broken uniformly by ``rng`` (one draw per call).

        The best cells of a state are cached: a stuck policy revisits the same state often.
        """
        key = (codes.shape, np.ascontiguousarray(codes).tobytes())
        best = self._best_cache.get(key)
        if best is None:
            scores = self.logits(codes)
            scores[np.isnan(scores)] = -np.inf  # a diverged network still acts (uniformly)
            best = np.flatnonzero(scores == scores.max())
            if len(self._best_cache) >= _ACT_CACHE_SIZE:
                self._best_cache.pop(next(iter(self._best_cache)))
            self._best_cache[key] = best
        r, c = divmod(int(best[int(rng.integers(len(best)))]), codes.shape[1])
        return r, c

    # ------------------------------------------------------------------ persistence
    def to_json(self) -> dict[str, Any]:
        """Settings, tokens, stats and float32 weights (base64, little-endian): JSON, no pickle."""
        if self.net is None:
            raise RuntimeError("FCNPolicy: nothing to save; call fit(demos) first")
        params = []
        for name, tensor in self.net.state_dict().items():
            arr = np.ascontiguousarray(tensor.detach().numpy(), dtype="<f4")
            params.append(
                {
                    "name": name,
                    "shape": list(arr.shape),
                    "float32_base64": base64.b64encode(arr.tobytes()).decode("ascii"),
                }
            )
        return {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "tokens": list(self.tokens),
            "settings": asdict(self.settings),
            "stats": {
                "training_seconds": self.training_seconds,
                "final_loss": self.final_loss,
                "steps_run": self.steps_run,
                "num_states": self.num_states,
            },
            "parameters": params,
        }

    @classmethod
    def from_json(cls, data: Any, where: str = "model") -> FCNPolicy:
        """Inverse of :meth:`to_json`; raises :class:`ModelFileError` on anything malformed."""
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ModelFileError(f'{where}: not an FCN model (expected "format": "{FORMAT}")')
        if data.get("format_version") != FORMAT_VERSION:
            raise ModelFileError(
                f"{where}: FCN format version {data.get('format_version')!r}; "
                f"this twolip reads version {FORMAT_VERSION}"
            )
        try:
            known = {f.name for f in fields(FCNSettings)}
            raw = dict(data["settings"])
            unknown = sorted(set(raw) - known)
            if unknown:
                raise InvalidSettingsError(f"unknown settings {', '.join(unknown)}")
            policy = cls([str(t) for t in data["tokens"]], FCNSettings(**raw))
            stats = dict(data.get("stats", {}))
            policy.training_seconds = float(stats.get("training_seconds", 0.0))
            policy.final_loss = float(stats.get("final_loss", math.nan))
            policy.steps_run = int(stats.get("steps_run", 0))
            policy.num_states = int(stats.get("num_states", 0))
            arrays = {
                str(p["name"]): np.frombuffer(
                    base64.b64decode(p["float32_base64"], validate=True), dtype="<f4"
                ).reshape([int(d) for d in p["shape"]])
                for p in data["parameters"]
            }
        except (KeyError, TypeError, ValueError, OverflowError) as exc:  # Overflow: int(inf)
            raise ModelFileError(f"{where}: malformed FCN model ({exc})") from None
        th = _torch()
        net = policy._build()
        expected = net.state_dict()
        if set(arrays) != set(expected):
            raise ModelFileError(
                f"{where}: parameters {sorted(arrays)} do not match the settings' network "
                f"{sorted(expected)}"
            )
        for name, ref in expected.items():
            if tuple(arrays[name].shape) != tuple(ref.shape):
                raise ModelFileError(
                    f"{where}: parameter {name} has shape {list(arrays[name].shape)}, "
                    f"expected {list(ref.shape)}"
                )
        net.load_state_dict({k: th.from_numpy(v.copy()) for k, v in arrays.items()})
        policy.net = net
        return policy
