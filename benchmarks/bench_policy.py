"""Time the "how to act" core on a synthetic feature matrix with a planted rule.

    .venv/bin/python benchmarks/bench_policy.py [--rows 20000] [--features 2000] [--density 0.05]

X is sparse-ish Boolean; y = (f0 and not f3) or (f7 and f11) with ``--noise`` of the labels
flipped, and every ``--dup``-th row a copy of an earlier row with the opposite label (feature
collisions, as real contrastive data has). It times :func:`find_collisions`,
:func:`propose_particles` (columns ordered by a random prior; twolip's trees, then scikit-learn's
on the same data) and :func:`infer_posterior`, and
checks the MAP against the planted rule on fresh rows. ``--wide-rows/--wide-features`` also
time ``find_collisions`` alone on a large library (default 100k x 3000).
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import ParamSpec, TypeVar

import numpy as np

from twolip.features.collisions import find_collisions
from twolip.policy.dnf import DNF
from twolip.policy.mixture import MixturePolicy
from twolip.policy.posterior import PosteriorSettings, infer_posterior
from twolip.policy.trees import default_prefix_sizes, propose_particles

P = ParamSpec("P")
T = TypeVar("T")
PLANTED = DNF((((0, True), (3, False)), ((7, True), (11, True))))


def synthetic(
    rng: np.random.Generator, n: int, m: int, density: float, noise: float, dup: int
) -> tuple[np.ndarray, np.ndarray]:
    X = rng.random((n, m)) < density
    X[:, [0, 3, 7, 11]] = rng.random((n, 4)) < 0.3
    y = PLANTED.evaluate(X) ^ (rng.random(n) < noise)
    if dup > 0:  # a row and its copy with the other label: one 1-1 collision each
        copies = np.arange(dup, n, dup)
        X[copies] = X[copies - 1]
        y[copies] = ~y[copies - 1]
    return X, y


def _short(text: str, limit: int = 160) -> str:
    return text if len(text) <= limit else text[: limit - 3] + "..."


def timed(label: str, fn: Callable[P, T], *args: P.args, **kwargs: P.kwargs) -> T:
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    print(f"{label:<42} {time.perf_counter() - t:8.3f} s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=20_000)
    ap.add_argument("--features", type=int, default=2_000)
    ap.add_argument("--density", type=float, default=0.05)
    ap.add_argument("--noise", type=float, default=0.002)
    ap.add_argument("--dup", type=int, default=50, help="every N-th row collides (0: none)")
    ap.add_argument("--seeds", type=int, default=5, help="trees per prefix")
    ap.add_argument("--wide-rows", type=int, default=100_000)
    ap.add_argument("--wide-features", type=int, default=3_000)
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    n, m = args.rows, args.features
    X, y = synthetic(rng, n, m, args.density, args.noise, args.dup)
    w = np.ones(n)
    log_priors = -rng.uniform(0.5, 3.0, m)
    order = np.argsort(-log_priors, kind="stable").tolist()
    print(f"X: {n} rows x {m} features, density {args.density}, {int(y.sum())} positives")

    report = timed("find_collisions", find_collisions, X, y)
    print(
        f"  {report.n_buckets} buckets, {report.n_mixed} mixed, {report.n_pairs} pairs, "
        f"R* = {report.r_star:.4f}"
    )
    sizes = default_prefix_sizes(m)
    seeds = tuple(range(args.seeds))
    label = f"propose_particles ({len(sizes)} prefixes x {len(seeds)})"
    candidates = timed(label, propose_particles, X, y, w, order, seeds=seeds)
    print(f"  {len(candidates)} distinct candidates")
    theirs = timed(
        "  the same with scikit-learn's trees",
        propose_particles,
        X,
        y,
        w,
        order,
        seeds=seeds,
        learner="sklearn",
    )
    print(f"  {len(theirs)} distinct candidates, {len(set(theirs) & set(candidates))} shared")
    settings = PosteriorSettings()
    post = timed("infer_posterior", infer_posterior, candidates, X, y, w, log_priors, settings)
    names = [f"f{j}" for j in range(m)]
    Xt, _ = synthetic(rng, n, m, args.density, 0.0, 0)
    yt = PLANTED.evaluate(Xt)
    map_rule = post.map_particle()
    agree = np.mean(map_rule.evaluate(Xt) == yt)
    print(f"  MAP agrees with the planted rule on fresh rows: {agree:.4f}")
    print(f"  MAP: {_short(map_rule.to_str(names))}  (complexity {map_rule.complexity():.0f})")
    for k in range(min(3, len(post.particles))):
        print(f"  w={post.weights[k]:.4f}  {_short(post.particles[k].to_str(names))}")

    policy = MixturePolicy(post.particles, post.weights)
    F = rng.random((m, 20, 20)) < args.density
    t = time.perf_counter()
    for _ in range(100):
        policy.choose(policy.scores(F), rng)
    print(
        f"{'MixturePolicy scores+choose (20x20 grid)':<42} {(time.perf_counter() - t) * 10:8.3f} ms"
    )

    if args.wide_rows > 0:
        Xw = rng.random((args.wide_rows, args.wide_features), dtype=np.float32) < args.density
        Xw[1::3] = Xw[0::3][: len(Xw[1::3])]  # a third of the rows repeat the one before
        yw = rng.random(args.wide_rows) < 0.1
        label = f"find_collisions {args.wide_rows} x {args.wide_features}"
        wide = timed(label, find_collisions, Xw, yw)
        print(f"  {wide.n_buckets} buckets, {wide.n_mixed} mixed, R* = {wide.r_star:.4f}")


if __name__ == "__main__":
    main()
