"""Ensembles of policies: several clones of one recipe drive as one agent.

Behaviour-cloned policies fail where their training data has gaps, and clones trained with different seeds have
different gaps (one seed of a car recipe finished the built-in maps A–C, another most random maps,
``docs/experiments.md``). A :class:`PolicyEnsemble` asks every member at every step: each member proposes its
deterministic action (for the mixture head the mean of its most probable component), and the ensemble takes the
proposal with the largest summed log-likelihood under all members (the vote). It always takes an action that
some member would take, and the one the others find most likely; averaging could land between two manoeuvres,
e.g. between passing an obstacle on the left and on the right.

An ensemble is saved as one zip file that holds an ``ensemble.json`` manifest and its members' SB3 zips as they
were (byte for byte), so ``demo-rl evaluate --agent ENSEMBLE.zip`` works as for one model. Build one with
``demo-rl ensemble MEMBER.zip ... --out ENSEMBLE.zip``. The members' model cards must agree (vehicle, observation,
residual setting, spaces); the ensemble drives as their card says.
An ensemble is for evaluation and deployment; it cannot be fine-tuned (fine-tune a member instead).
"""

from __future__ import annotations

import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demo_rl.errors import ConfigError, ModelError
from demo_rl.jsonsafe import loads_bounded
from demo_rl.policies.bounded import (
    ENSEMBLE_MANIFEST,
    MAX_ENSEMBLE_MEMBERS,
    MAX_JSON_DEPTH,
    MAX_MANIFEST_BYTES,
    MAX_MEMBER_BYTES,
    is_ensemble_zip,
    open_zip,
    read_entry,
)
from demo_rl.policies.card import CARD_NAME, MAX_PARAMETERS, ModelCard, read_card
from demo_rl.policies.loader import LoadedPolicy, card_parameters, load_policy, policy_file

RULE = "vote"
"""How the members' proposals become the ensemble's action (the module docstring); the manifest records it."""

MANIFEST = ENSEMBLE_MANIFEST
"""The name of the manifest inside an ensemble zip."""
FORMAT = "demo-rl-ensemble"
"""The manifest's ``format`` field."""
VERSION = 1
"""The manifest's ``version`` field."""


class PolicyEnsemble:
    """Loaded policies that act as one: what evaluation and DAgger's expert use of a model.

    Args:
        members: at least two :class:`~demo_rl.policies.loader.LoadedPolicy` whose cards agree.

    Raises:
        ConfigError: fewer than two members.
        ModelError: members whose cards disagree (vehicle, observation, residual setting, spaces).
    """

    def __init__(self, members: Sequence[LoadedPolicy]) -> None:
        if len(members) < 2:
            raise ConfigError(f"an ensemble needs at least 2 members, got {len(members)}")
        self.members = list(members)
        self.sources = [m.source for m in self.members]
        first = self.members[0]
        for m in self.members[1:]:
            _check_same(first, m)
        self.card: ModelCard = first.card
        self.observation_space = first.observation_space
        self.action_space = first.action_space

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The ensemble's action for one observation or a batch, clipped to the action space (as SB3's
        ``predict``). With ``deterministic=False`` every member samples its proposal; the vote is the same."""
        import torch as th

        policy = self.members[0].policy
        obs, vectorized = policy.obs_to_tensor(observation)
        with th.no_grad():
            dists = [m.policy.get_distribution(obs) for m in self.members]
            proposals = [d.get_actions(deterministic=deterministic) for d in dists]  # M × (n, action_dim)
            stacked = th.stack(proposals)  # (M, n, action_dim)
            # score[j, b]: the summed log-likelihood of proposal j at batch row b under all members
            score = sum(_log_likelihoods(d, stacked) for d in dists)
            assert isinstance(score, th.Tensor)
            best = score.argmax(0)
            action = stacked[best, th.arange(best.shape[0])]
        out = np.clip(action.cpu().numpy(), self.action_space.low, self.action_space.high)
        if not vectorized:
            out = out.squeeze(0)
        return out, None

    @classmethod
    def load(cls, path: str | Path) -> PolicyEnsemble:
        """Load an ensemble zip written by :func:`build_ensemble`, reading one member at a time within the caps
        of :mod:`demo_rl.policies.bounded` and the members' joint parameter budget (``MAX_PARAMETERS``).

        Raises:
            ModelError: not an ensemble zip, a broken manifest, too many or repeated members, or a member that
                cannot be loaded.
        """
        path = Path(path)
        members, total = [], 0
        with open_zip(path, str(path), max_entries=MAX_ENSEMBLE_MEMBERS + 1) as zf:
            names = _read_manifest(zf, path)["members"]
            for name in names:
                where = f"{path}:{name}"
                try:
                    blob = read_entry(zf, name, MAX_MEMBER_BYTES, where)
                except KeyError:
                    raise ModelError(f"{path}: {MANIFEST} lists {name[:80]!r}, which is not in the zip") from None
                total += _member_parameters(blob, where)
                if total > MAX_PARAMETERS:
                    raise ModelError(
                        f"{path}: the members up to {name[:80]} hold {total:,} parameters, over the budget of "
                        f"{MAX_PARAMETERS:,}"
                    )
                members.append(load_policy(blob, where))
                del blob
        try:
            return cls(members)
        except ConfigError as exc:
            raise ModelError(f"{path}: {exc}") from None


def _member_parameters(blob: bytes, where: str) -> int:
    """The parameters a member's card implies (its card is read; its weights are not)."""
    with open_zip(blob, where) as zf:
        if CARD_NAME not in zf.namelist():
            return 0  # load_policy refuses it with the reason
        return card_parameters(read_card(zf, where))


def _log_likelihoods(dist: Any, proposals: Any) -> Any:
    """log π(a | s) under ``dist`` (a batch of n states) of every row of ``proposals`` (M, n, action_dim): (M, n).

    One call per member: the mixture head's and SB3's Gaussian's torch distributions broadcast over the leading M
    (SB3's own ``DiagGaussianDistribution.log_prob`` sums over dimension 1, right only for (n, action_dim))."""
    from demo_rl.policies.mixture import GaussianMixtureDistribution

    if isinstance(dist, GaussianMixtureDistribution):
        return dist.log_prob(proposals)
    return dist.distribution.log_prob(proposals).sum(-1)


def is_ensemble_file(path: str | Path) -> bool:
    """Whether ``path`` is a zip file with an ensemble manifest."""
    return is_ensemble_zip(path, MANIFEST)


def load_model(spec: str | Path) -> Any:
    """A model zip, an ensemble zip or a run folder, loaded: a :class:`LoadedPolicy` or a
    :class:`PolicyEnsemble` (both have ``predict``, ``card`` and the spaces).

    Raises:
        ModelError: anything that cannot be read as either.
    """
    path = policy_file(spec)
    if not path.is_file():
        raise ModelError(f"{path}: no such model file")
    if not zipfile.is_zipfile(path):
        raise ModelError(f"{path}: not a model zip file")
    if is_ensemble_file(path):
        return PolicyEnsemble.load(path)
    return load_policy(path, str(path))


def build_ensemble(member_files: Sequence[str | Path], out: str | Path) -> PolicyEnsemble:
    """Load ``member_files`` (model zips, or run folders with a ``policy.zip`` or ``model.zip``), check that they
    fit together and write the ensemble zip ``out``.

    Raises:
        ConfigError: fewer than two members, or ``out`` among the members.
        ModelError: a member that cannot be loaded (or is itself an ensemble), or members that do not fit.
    """
    files = [policy_file(p) for p in member_files]
    out = Path(out)
    if any(p.resolve() == out.resolve() for p in files):
        raise ConfigError(f"{out}: the output file is one of the members")
    if len(files) > MAX_ENSEMBLE_MEMBERS:
        raise ConfigError(f"an ensemble has at most {MAX_ENSEMBLE_MEMBERS} members, got {len(files)}")
    resolved = [p.resolve() for p in files]
    for i, p in enumerate(resolved):
        if p in resolved[:i]:
            raise ConfigError(f"{files[i]}: listed twice (an ensemble's members must differ)")
    members, total = [], 0
    for p in files:
        if is_ensemble_file(p):
            raise ModelError(f"{p}: is an ensemble itself; list its members instead")
        if p.stat().st_size > MAX_MEMBER_BYTES:
            raise ModelError(f"{p}: {p.stat().st_size:,} bytes, over the limit of {MAX_MEMBER_BYTES:,} for a member")
        members.append(load_policy(p, str(p)))
        total += card_parameters(members[-1].card)
        if total > MAX_PARAMETERS:
            raise ModelError(
                f"{p}: the members up to it hold {total:,} parameters, over the budget of {MAX_PARAMETERS:,}"
            )
    ensemble = PolicyEnsemble(members)
    _write_zip(out, files)
    return ensemble


def _write_zip(path: Path, member_files: Sequence[Path]) -> None:
    """The ensemble zip: the manifest, then ``member_files`` byte for byte (written beside, then moved in place)."""
    names = [f"member_{i}.zip" for i in range(len(member_files))]
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "rule": RULE,
        "members": names,
        "sources": [str(p) for p in member_files],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED) as zf:
        zf.writestr(MANIFEST, json.dumps(manifest, indent=2) + "\n")
        for name, src in zip(names, member_files, strict=True):
            zf.write(src, name)
    tmp.replace(path)


def _read_manifest(zf: zipfile.ZipFile, path: Path) -> dict[str, Any]:
    try:
        blob = read_entry(zf, MANIFEST, MAX_MANIFEST_BYTES, str(path))
        manifest = loads_bounded(blob, max_depth=MAX_JSON_DEPTH, max_bytes=MAX_MANIFEST_BYTES)
    except KeyError:
        raise ModelError(f"{path}: no {MANIFEST} in the zip") from None
    except ValueError as exc:
        raise ModelError(f"{path}: {MANIFEST} is not valid JSON ({str(exc)[:160]})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelError(f"{path}: {MANIFEST} is not a demo-rl ensemble manifest")
    if manifest.get("version") != VERSION:
        raise ModelError(
            f"{path}: ensemble format version {manifest.get('version')!r:.40}; this demo-rl reads {VERSION}"
        )
    members = manifest.get("members")
    if not isinstance(members, list) or not all(isinstance(m, str) for m in members):
        raise ModelError(f"{path}: {MANIFEST} has no list of member files")
    if not 2 <= len(members) <= MAX_ENSEMBLE_MEMBERS:
        raise ModelError(
            f"{path}: {MANIFEST} lists {len(members):,} members; an ensemble has 2 to {MAX_ENSEMBLE_MEMBERS}"
        )
    if len(set(members)) != len(members):
        dup = next(m for i, m in enumerate(members) if m in members[:i])
        raise ModelError(f"{path}: {MANIFEST} lists the member {dup[:80]!r} twice")
    if manifest.get("rule") != RULE:
        raise ModelError(f"{path}: unknown ensemble rule {manifest.get('rule')!r:.40} (this demo-rl votes: {RULE!r})")
    return manifest


def _check_same(a: LoadedPolicy, b: LoadedPolicy) -> None:
    ca, cb = a.card, b.card
    same = (ca.vehicle, ca.observation, ca.residual, ca.observation_space, ca.action_space) == (
        cb.vehicle,
        cb.observation,
        cb.residual,
        cb.observation_space,
        cb.action_space,
    )
    if not same:
        raise ModelError(
            f"{b.source}: is {cb.describe()} observing {cb.observation_space.shape}, unlike {a.source} "
            f"({ca.describe()}, {ca.observation_space.shape}); members must share vehicle, observation and spaces"
        )
