"""``python -m rl convert``: a trial folder's pickled policies, rewritten as data only.

Trial folders saved before policies were data only hold SB3's
``policy.zip`` (whose ``data`` entry is cloudpickled) and
``vecnormalize.pkl`` (a pickled ``VecNormalize``). Unpickling runs whatever
code a file names, so nothing else in :mod:`rl` reads them
(:class:`~rl.errors.PickledPolicyError`). This module is the one place
that does, when the user asks for it on a folder they trust: for the final
policy and every checkpoint it loads them with stable-baselines3 and writes
``policy.json`` and ``policy.safetensors`` beside them
(:func:`rl.policy_io.save_policy_files`, each file atomically).
``policy.json`` keeps the sha256 of the pickled files in
``converted_from``, so requests and records that name ``policy.zip`` and
its sha256 still resolve (:mod:`rl.warmstart`). The pickled files are then
removed, unless ``keep``. A slot that already has ``policy.json`` is left
as it is.
"""

from __future__ import annotations

import logging
import os
import pickle
from pathlib import Path

from records import sha256_file

from .errors import PolicyFileError, PolicyNotFoundError
from .policy_io import META_FILE, PICKLE_FILES, POLICY_FILE, save_policy_files

__all__ = ["convert_slot", "convert_trial"]

log = logging.getLogger("rl")


def convert_slot(slot: str | os.PathLike[str], keep: bool = False) -> bool:
    """Convert the pickled policy in ``slot``; ``False`` if it had none or is already converted.

    Unpickles ``policy.zip`` and ``vecnormalize.pkl``: only for folders the user trusts.

    Raises:
        PolicyFileError: a pickled file cannot be read.
    """
    from stable_baselines3 import PPO

    d = Path(slot)
    zip_file, pkl_file = (d / n for n in PICKLE_FILES)
    if (d / META_FILE).exists() or not zip_file.is_file():
        return False
    path = zip_file
    try:
        model = PPO.load(zip_file, device="cpu")
        vecnorm = None
        if pkl_file.is_file():
            path = pkl_file
            with open(pkl_file, "rb") as f:
                vecnorm = pickle.load(f)  # noqa: S301 - the user vouches for this folder
    except Exception as exc:  # noqa: BLE001 - an unpickled file can raise anything
        why = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise PolicyFileError(path, f"cannot be read ({type(exc).__name__}: {why})") from None
    source = {
        "policy_zip": sha256_file(zip_file),
        "vecnormalize_pkl": sha256_file(pkl_file) if vecnorm is not None else None,
    }
    save_policy_files(model, vecnorm, d, converted_from=source)
    if not keep:
        zip_file.unlink()
        pkl_file.unlink(missing_ok=True)
    return True


def convert_trial(trial_dir: str | os.PathLike[str], keep: bool = False) -> list[Path]:
    """Convert the final policy and every checkpoint of ``trial_dir``; returns the slots converted.

    Raises:
        PolicyNotFoundError: the folder holds no policy at all.
        PolicyFileError: a pickled file cannot be read (the slots before it are converted).
    """
    d = Path(trial_dir)
    slots = [d, *sorted(p for p in (d / "checkpoints").glob("*") if p.is_dir())]
    saved = [s for s in slots if any((s / n).is_file() for n in (*PICKLE_FILES, POLICY_FILE))]
    if not saved:
        raise PolicyNotFoundError(d / POLICY_FILE)
    done = []
    for slot in saved:
        if convert_slot(slot, keep=keep):
            log.info("%s: converted to %s and %s", slot, META_FILE, POLICY_FILE)
            done.append(slot)
    return done
