"""Ensembles of policies: several clones of one recipe drive as one agent.

Behaviour-cloned policies fail where their training data has gaps, and clones trained with different seeds have
different gaps (``models/README.md``: one seed of the car recipe finishes the built-in maps A–C, another most
random maps). A :class:`PolicyEnsemble` asks every member at every step:

* ``vote`` (the default): each member proposes its deterministic action (for the mixture head the mean of its
  most probable component), and the ensemble takes the proposal with the largest summed log-likelihood under
  all members. It always takes an action that some member would take, and the one the others find most
  likely; averaging could land between two manoeuvres, e.g. between passing an obstacle on the left and on
  the right.
* ``mean``: the mean of the proposals.

An ensemble is saved as one zip file that holds an ``ensemble.json`` manifest and its members' SB3 zips as they
were (byte for byte), so ``demo-rl evaluate --agent ENSEMBLE.zip`` works as for one model. Build one with
``demo-rl ensemble MEMBER.zip ... --out ENSEMBLE.zip``. The members must observe the same layout (spaces and
the standstill clock settings of :func:`demo_rl.policy.standstill_clock`) and act in the same action space.
An ensemble is for evaluation and deployment; it cannot be fine-tuned (fine-tune a member instead).
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np

from demo_rl.errors import ConfigError, ModelError
from demo_rl.policy import OBSERVATION_ATTR, load_ppo, policy_file
from demo_rl.residual import RESIDUAL_ATTR, describe_residual, residual_of

Rule = Literal["vote", "mean"]
RULES: tuple[Rule, ...] = ("vote", "mean")
"""How the members' proposals become the ensemble's action (see the module docstring)."""

MANIFEST = "ensemble.json"
"""The name of the manifest inside an ensemble zip."""
FORMAT = "demo-rl-ensemble"
"""The manifest's ``format`` field."""
VERSION = 1
"""The manifest's ``version`` field."""


class PolicyEnsemble:
    """Loaded SB3 models that act as one: the part of an SB3 model that the evaluation uses.

    Args:
        members: at least two loaded SB3 models (``PPO.load``) with the same spaces and observation options.
        rule: ``vote`` or ``mean`` (module docstring).
        sources: where each member came from (file names, for the manifest and messages).

    Raises:
        ConfigError: fewer than two members, or an unknown rule.
        ModelError: members that observe or act differently.
    """

    def __init__(self, members: Sequence[Any], rule: str = "vote", sources: Sequence[str] | None = None) -> None:
        if rule not in RULES:
            raise ConfigError(f"unknown ensemble rule {rule!r}: use one of {', '.join(RULES)}")
        if len(members) < 2:
            raise ConfigError(f"an ensemble needs at least 2 members, got {len(members)}")
        self.members = list(members)
        self.rule = rule
        self.sources = list(sources) if sources is not None else [f"member {i}" for i in range(len(members))]
        first = self.members[0]
        for name, m in zip(self.sources[1:], self.members[1:], strict=True):
            _check_same(first, m, self.sources[0], name)
        self.observation_space = first.observation_space
        self.action_space = first.action_space
        setattr(self, OBSERVATION_ATTR, dict(getattr(first, OBSERVATION_ATTR, None) or {}))
        if getattr(first, RESIDUAL_ATTR, None):  # residual members (all alike): the ensemble corrects the same base
            setattr(self, RESIDUAL_ATTR, dict(getattr(first, RESIDUAL_ATTR)))

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The ensemble's action for one observation or a batch, clipped to the action space (as SB3's
        ``predict``). With ``deterministic=False`` every member samples its proposal; the rule is the same."""
        import torch as th

        policy = self.members[0].policy
        obs, vectorized = policy.obs_to_tensor(observation)
        with th.no_grad():
            dists = [m.policy.get_distribution(obs) for m in self.members]
            proposals = [d.get_actions(deterministic=deterministic) for d in dists]  # M × (n, action_dim)
            stacked = th.stack(proposals)  # (M, n, action_dim)
            if self.rule == "mean":
                action = stacked.mean(0)
            else:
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
        """Load an ensemble zip written by :func:`build_ensemble`.

        Raises:
            ModelError: not an ensemble zip, a broken manifest, or a member that cannot be loaded.
        """
        path = Path(path)
        try:
            with zipfile.ZipFile(path) as zf:
                manifest = _read_manifest(zf, path)
                blobs = [zf.read(name) for name in manifest["members"]]
        except (zipfile.BadZipFile, KeyError, OSError) as exc:
            raise ModelError(f"{path}: cannot read the ensemble ({type(exc).__name__}: {exc})") from None
        sources = [str(s) for s in manifest.get("sources", manifest["members"])]
        members = [_load_member(blob, f"{path}:{name}") for blob, name in zip(blobs, manifest["members"], strict=True)]
        try:
            return cls(members, manifest["rule"], sources)
        except ConfigError as exc:
            raise ModelError(f"{path}: {exc}") from None


def _log_likelihoods(dist: Any, proposals: Any) -> Any:
    """log π(a | s) under ``dist`` (a batch of n states) of every row of ``proposals`` (M, n, action_dim): (M, n).

    One call per member: the mixture head's and SB3's Gaussian's torch distributions broadcast over the leading M
    (SB3's own ``DiagGaussianDistribution.log_prob`` sums over dimension 1, right only for (n, action_dim))."""
    from demo_rl.mixture import GaussianMixtureDistribution

    if isinstance(dist, GaussianMixtureDistribution):
        return dist.log_prob(proposals)
    return dist.distribution.log_prob(proposals).sum(-1)


def is_ensemble_file(path: str | Path) -> bool:
    """Whether ``path`` is a zip file with an ensemble manifest."""
    try:
        with zipfile.ZipFile(path) as zf:
            return MANIFEST in zf.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def build_ensemble(member_files: Sequence[str | Path], out: str | Path, rule: str = "vote") -> PolicyEnsemble:
    """Load ``member_files`` (SB3 zips, or run folders with a ``policy.zip`` or ``model.zip``), check that they fit
    together and write the ensemble zip ``out``.

    Raises:
        ConfigError: fewer than two members, an unknown rule, or ``out`` among the members.
        ModelError: a member that cannot be loaded (or is itself an ensemble), or members that do not fit.
    """
    files = [policy_file(p) for p in member_files]
    out = Path(out)
    if any(p.resolve() == out.resolve() for p in files):
        raise ConfigError(f"{out}: the output file is one of the members")
    members = []
    for p in files:
        if is_ensemble_file(p):
            raise ModelError(f"{p}: is an ensemble itself; list its members instead")
        members.append(_load_member(p.read_bytes(), str(p)))
    ensemble = PolicyEnsemble(members, rule, [str(p) for p in files])
    _write_zip(out, ensemble.rule, files)
    return ensemble


def _write_zip(path: Path, rule: str, member_files: Sequence[Path]) -> None:
    """The ensemble zip: the manifest, then ``member_files`` byte for byte (written beside, then moved in place)."""
    names = [f"member_{i}.zip" for i in range(len(member_files))]
    manifest = {
        "format": FORMAT,
        "version": VERSION,
        "rule": rule,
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
        manifest = json.loads(zf.read(MANIFEST))
    except (KeyError, ValueError) as exc:
        raise ModelError(f"{path}: no readable {MANIFEST} ({type(exc).__name__})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise ModelError(f"{path}: {MANIFEST} is not a demo-rl ensemble manifest")
    if manifest.get("version") != VERSION:
        raise ModelError(f"{path}: ensemble format version {manifest.get('version')!r}; this demo-rl reads {VERSION}")
    members = manifest.get("members")
    if not isinstance(members, list) or not all(isinstance(m, str) for m in members):
        raise ModelError(f"{path}: {MANIFEST} has no list of member files")
    if manifest.get("rule") not in RULES:
        raise ModelError(f"{path}: unknown ensemble rule {manifest.get('rule')!r} (known: {', '.join(RULES)})")
    return manifest


def _load_member(blob: bytes, where: str) -> Any:
    return load_ppo(io.BytesIO(blob), where, what="member")


def _check_same(a: Any, b: Any, name_a: str, name_b: str) -> None:
    oa, ob = a.observation_space, b.observation_space
    if oa.shape != ob.shape or not (np.allclose(oa.low, ob.low) and np.allclose(oa.high, ob.high)):
        raise ModelError(f"{name_b}: observes {ob.shape}, unlike {name_a} ({oa.shape}); members must share a layout")
    aa, ab = a.action_space, b.action_space
    if aa.shape != ab.shape or not (np.allclose(aa.low, ab.low) and np.allclose(aa.high, ab.high)):
        raise ModelError(f"{name_b}: acts in {ab}, unlike {name_a} ({aa})")
    from demo_rl.policy import describe_clock, standstill_clock

    ca, cb = standstill_clock(a), standstill_clock(b)
    if ca != cb:  # the spaces tell whether a member has the clock; its zip tells the clock's settings
        raise ModelError(
            f"{name_b}: its standstill clock ({describe_clock(cb)}) differs from {name_a}'s ({describe_clock(ca)})"
        )
    ra, rb = residual_of(a), residual_of(b)
    if ra != rb:
        raise ModelError(
            f"{name_b}: its residual setting ({describe_residual(rb)}) differs from {name_a}'s "
            f"({describe_residual(ra)})"
        )
