"""The policy file: a zip of ``policy.json`` and ``.npy`` arrays; nothing in it runs code.

``policy.json`` holds the format name and version, the library version, the config, per-step
metadata, the training figures and a SHA-256 manifest of every array; the arrays are written
with ``allow_pickle=False`` and read back the same way.  The archive is stored (not deflated)
with fixed member metadata, so the same policy always gives the same bytes.  Loading trusts
nothing in the file: any defect raises :class:`~slampilot.errors.PolicyFileError` with a
one-line message.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..config import config_from_dict, migrate_renamed
from ..errors import PolicyFileError, SlampilotError
from ..fileio import (FileTooLargeError, NotRegularFileError, atomic_write_bytes,
                      describe_os_error, loads_finite_json, npy_array, read_bounded,
                      stored_zip_problem)
from .network_policy import HEADS, NetworkPolicy
from .policy import Policy
from .svm import ARRAY_DTYPES, ARRAY_NAMES, F8, OneStepClassifier

FORMAT_NAME = "slampilot-policy"
FORMAT_VERSION = 1

_HEADER = "policy.json"
_ARRAY_DTYPES = {**ARRAY_DTYPES, "action_params": F8, "weight": np.dtype("<f4"),
                 "bias": np.dtype("<f4"), "action_low": F8, "action_high": F8}
MAX_LAYERS = 64
"""The most dense layers a network policy file may declare."""
# Fixed zip metadata so that the same policy always gives the same bytes.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)
_ZIP_MODE = 0o100644 << 16  # regular file, rw-r--r--
_MAX_HEADER_BYTES = 16 << 20
MAX_POLICY_BYTES = 1 << 30
"""The largest policy file read (the paper's policies are well under a megabyte)."""
_NPY_HEADER_SLACK = 65536 + 16  # the largest .npy header numpy writes, plus magic/length


def _members(policy) -> list[tuple[str, np.ndarray]]:
    out = [("action_params.npy", policy.params)]
    for t, s in enumerate(policy.steps):
        for name in ARRAY_NAMES:
            out.append((f"steps/{t}/{name}.npy", getattr(s, name)))
    return out

def policy_to_bytes(policy) -> bytes:
    """The file contents of ``policy`` (a PSDP :class:`Policy` or a
    :class:`~slampilot.learning.network_policy.NetworkPolicy`); the same policy always gives
    the same bytes."""
    if isinstance(policy, NetworkPolicy):
        return _archive(_network_header(policy), _network_members(policy))
    header = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "library_version": __version__,
        "config": policy.config.to_dict(),
        "horizon": policy.horizon,
        "lookahead": policy.lookahead,
        "action_params_shape": list(policy.params.shape),
        "steps": [{"step": t + 1, "kind": "constant" if s.is_constant else "svm",
                   "n_classes": s.n_classes, "n_support_vectors": s.n_support_vectors,
                   "n_features": s.n_features, "gamma": s.gamma}
                  for t, s in enumerate(policy.steps)],
        "training": policy.training,
    }
    return _archive(header, _members(policy))


def _archive(header: dict, members: list[tuple[str, np.ndarray]]) -> bytes:
    """The zip of ``header`` (with the manifest of ``members`` added as ``arrays``) and the
    members as ``.npy`` files."""
    blobs: list[tuple[str, bytes]] = []
    manifest: dict[str, Any] = {}
    for name, arr in members:
        kind = name.rsplit("/", 1)[-1][:-4]
        arr = np.ascontiguousarray(arr, dtype=_ARRAY_DTYPES[kind])
        buf = io.BytesIO()
        np.save(buf, arr, allow_pickle=False)
        raw = buf.getvalue()
        blobs.append((name, raw))
        manifest[name] = {"sha256": hashlib.sha256(raw).hexdigest(),
                          "dtype": arr.dtype.str, "shape": list(arr.shape)}
    header = {**header, "arrays": manifest}
    text = json.dumps(header, sort_keys=True, indent=1, allow_nan=False) + "\n"
    out = io.BytesIO()
    # Stored, not deflated: the bytes then depend on nothing but the content (no zlib
    # version), and reading can bound every member by the archive's own size.
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as zf:
        for name, raw in [(_HEADER, text.encode("utf-8"))] + blobs:
            zi = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            zi.compress_type = zipfile.ZIP_STORED
            zi.create_system = 3  # the default depends on the platform
            zi.external_attr = _ZIP_MODE
            zf.writestr(zi, raw)
    return out.getvalue()


def _network_members(policy: NetworkPolicy) -> list[tuple[str, np.ndarray]]:
    out = []
    for i, (w, b) in enumerate(zip(policy.weights, policy.biases)):
        out += [(f"layers/{i}/weight.npy", w), (f"layers/{i}/bias.npy", b)]
    if policy.bounds is not None:
        out += [("action_low.npy", policy.bounds[0]), ("action_high.npy", policy.bounds[1])]
    return out


def _network_header(policy: NetworkPolicy) -> dict:
    return {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "policy_kind": NetworkPolicy.kind,
        "library_version": __version__,
        "config": policy.config.to_dict(),
        "horizon": policy.horizon,
        "lookahead": policy.lookahead,
        "network": {"algo": policy.algo, "activations": list(policy.activations),
                    "head": policy.head, "remaining_in_obs": policy.remaining_in_obs,
                    "layers": len(policy.weights)},
        "training": policy.training,
    }


def save_policy(policy: Policy, path: str | Path) -> None:
    """Write the policy file atomically (readers see the old file or the whole new one)."""
    atomic_write_bytes(path, policy_to_bytes(policy))


def load_policy(path: str | Path) -> Policy:
    """Read and verify a policy file.

    Raises
    ------
    PolicyFileError
        Missing or unreadable file, not a regular file (a FIFO, a device), larger than
        :data:`MAX_POLICY_BYTES`, not a zip, truncated, tampered with (SHA-256 or CRC
        mismatch), foreign, another format version, pickled/object arrays, or arrays and
        metadata that do not fit together.
    """
    p = Path(path)
    try:
        data = read_bounded(p, MAX_POLICY_BYTES)
    except (NotRegularFileError, FileTooLargeError) as exc:
        raise PolicyFileError(f"policy file {p}: {exc.strerror}") from None
    except OSError as exc:
        raise PolicyFileError(f"policy file {p}: cannot read ({describe_os_error(exc)})") \
            from None
    except MemoryError:
        raise PolicyFileError(f"policy file {p}: out of memory reading it") from None
    return policy_from_bytes(data, source=str(p))


def policy_from_bytes(data: bytes, source: str = "<bytes>") -> Policy:
    """Parse the contents of a policy file; see :func:`load_policy`."""
    try:
        return _parse(bytes(data))
    except PolicyFileError as exc:
        raise PolicyFileError(_one_line(f"policy file {source}: {exc}")) from None
    except Exception as exc:  # noqa: BLE001 - a bad file must never escape as a traceback
        raise PolicyFileError(_one_line(
            f"policy file {source}: malformed ({type(exc).__name__}: {exc})")) from None


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _bad(msg: str) -> PolicyFileError:
    return PolicyFileError(msg)


def _parse(data: bytes) -> Policy:
    if not data.startswith(b"PK\x03\x04"):
        raise _bad("not a slampilot policy file (not a zip archive)")
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError) as exc:
        raise _bad(f"not a readable zip archive, truncated or corrupt ({exc})") from None
    with zf:
        infos = zf.infolist()
        why = stored_zip_problem(infos, len(data))
        if why:
            raise _bad(why)
        names = [i.filename for i in infos]
        if _HEADER not in names:
            raise _bad(f"not a slampilot policy file (no {_HEADER})")

        def read(name: str, limit: int) -> bytes:
            if zf.getinfo(name).file_size > limit:  # stored, and no larger than the file
                raise _bad(f"member {name}: larger than its declared contents")
            try:
                return zf.read(name)
            except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
                raise _bad(f"member {name}: corrupt ({exc})") from None

        try:
            header = loads_finite_json(read(_HEADER, _MAX_HEADER_BYTES).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise _bad(f"{_HEADER} is not valid JSON ({exc})") from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise _bad("not a slampilot policy file (foreign format)")
        version = header.get("format_version")
        if type(version) is not int or version != FORMAT_VERSION:
            raise _bad(f"format version {version!r} is not supported "
                       f"(this slampilot {__version__} reads version {FORMAT_VERSION})")

        cfg_dict = _field(header, "config", dict)
        try:
            cfg = config_from_dict(migrate_renamed(cfg_dict))  # files of 0.1.0 too
        except SlampilotError as exc:
            raise _bad(f"stored config is invalid: {exc}") from None
        kind = header.get("policy_kind", "psdp")
        if kind == NetworkPolicy.kind:
            return _parse_network(header, cfg, names, read)
        if kind != "psdp":
            raise _bad(f"policy kind {kind!r} is not one this slampilot {__version__} reads")
        steps_meta = _field(header, "steps", list)
        T = len(steps_meta)
        if T != cfg.psdp.horizon or _field(header, "horizon", int) != T:
            raise _bad(f"{T} steps stored but psdp.horizon is {cfg.psdp.horizon}")
        if _field(header, "lookahead", int) != cfg.lookahead:
            raise _bad("stored lookahead does not match the config")
        training = _field(header, "training", dict)
        expected = ["action_params.npy"] + [f"steps/{t}/{a}.npy" for t in range(T)
                                            for a in ARRAY_NAMES]
        arrays = _read_members(header, expected, names, read)

    params = arrays["action_params.npy"]
    if list(params.shape) != _field(header, "action_params_shape", list):
        raise _bad("action_params shape does not match its metadata")
    steps = []
    for t, meta in enumerate(steps_meta):
        if not isinstance(meta, dict):
            raise _bad(f"step {t + 1}: metadata is not an object")
        kw = {a: arrays[f"steps/{t}/{a}.npy"] for a in ARRAY_NAMES}
        try:
            clf = OneStepClassifier(**kw, gamma=_field(meta, "gamma", float),
                                    n_features=_field(meta, "n_features", int))
        except ValueError as exc:
            raise _bad(f"step {t + 1}: {exc}") from None
        kind = "constant" if clf.is_constant else "svm"
        if (meta.get("kind") != kind or meta.get("n_classes") != clf.n_classes
                or meta.get("n_support_vectors") != clf.n_support_vectors
                or meta.get("step") != t + 1):
            raise _bad(f"step {t + 1}: metadata does not match its arrays")
        steps.append(clf)
    try:
        return Policy(cfg, steps, params=params, training=training,
                      written_by=header.get("library_version"))
    except ValueError as exc:
        raise _bad(str(exc)) from None


def _read_members(header: dict, expected: list[str], names: list[str], read
                  ) -> dict[str, np.ndarray]:
    """The arrays ``expected``, checked against the manifest and the archive's members."""
    manifest = _field(header, "arrays", dict)
    if set(manifest) != set(expected):
        raise _bad("the array manifest does not list the expected members")
    extra = sorted(set(names) - set(expected) - {_HEADER})
    missing = sorted(set(expected) - set(names))
    if extra:
        raise _bad(f"unexpected member(s): {', '.join(extra[:3])}")
    if missing:
        raise _bad(f"missing member(s): {', '.join(missing[:3])}")
    return {name: _read_array(name, manifest[name], read) for name in expected}


def _parse_network(header: dict, cfg, names: list[str], read) -> NetworkPolicy:
    """A network policy: its layers and box from the arrays, the rest from the header."""
    net = _field(header, "network", dict)
    if _field(header, "lookahead", int) != cfg.lookahead:
        raise _bad("stored lookahead does not match the config")
    n_layers = _field(net, "layers", int)
    if not 1 <= n_layers <= MAX_LAYERS:
        raise _bad(f"network: {n_layers} layers (expected 1..{MAX_LAYERS})")
    head = _field(net, "head", str)
    if head not in HEADS:
        raise _bad(f"network: unknown head {head!r}")
    remaining = net.get("remaining_in_obs")
    if not isinstance(remaining, bool):
        raise _bad("metadata field 'remaining_in_obs' is missing or not a bool")
    acts = _field(net, "activations", list)
    if not all(isinstance(a, str) for a in acts):
        raise _bad("network: activations must be strings")
    expected = [f"layers/{i}/{p}.npy" for i in range(n_layers) for p in ("weight", "bias")]
    if head != "argmax":
        expected += ["action_low.npy", "action_high.npy"]
    arrays = _read_members(header, expected, names, read)
    low = arrays.get("action_low.npy")
    high = arrays.get("action_high.npy")
    try:
        return NetworkPolicy(
            cfg, [arrays[f"layers/{i}/weight.npy"] for i in range(n_layers)],
            [arrays[f"layers/{i}/bias.npy"] for i in range(n_layers)], acts, head,
            _field(header, "horizon", int), remaining, low=low, high=high,
            algo=_field(net, "algo", str), training=_field(header, "training", dict),
            written_by=header.get("library_version"))
    except ValueError as exc:
        raise _bad(str(exc)) from None


def _field(d: dict, key: str, kind: type):
    v = d.get(key)
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool) if kind is float
          else type(v) is int if kind is int else isinstance(v, kind))
    if not ok:
        raise _bad(f"metadata field {key!r} is missing or not a{'n' if kind is int else ''} "
                   f"{kind.__name__}")
    return float(v) if kind is float else v


def _read_array(name: str, entry: Any, read) -> np.ndarray:
    kind = name.rsplit("/", 1)[-1][:-4]
    want = _ARRAY_DTYPES[kind]
    if not isinstance(entry, dict):
        raise _bad(f"member {name}: manifest entry is not an object")
    sha, dtype, shape = entry.get("sha256"), entry.get("dtype"), entry.get("shape")
    if not (isinstance(sha, str) and isinstance(dtype, str) and isinstance(shape, list)
            and all(type(s) is int and s >= 0 for s in shape)):
        raise _bad(f"member {name}: malformed manifest entry")
    if dtype != want.str:
        raise _bad(f"member {name}: dtype {dtype} is not {want.str}")
    nbytes = want.itemsize * math.prod(shape)
    raw = read(name, nbytes + _NPY_HEADER_SLACK)
    if hashlib.sha256(raw).hexdigest() != sha:
        raise _bad(f"member {name}: SHA-256 does not match the manifest (tampered or corrupt)")
    if not raw.startswith(b"\x93NUMPY"):
        raise _bad(f"member {name}: not a .npy array")
    try:
        arr = npy_array(raw)  # its header checked against its size before any allocation
    except ValueError as exc:  # object arrays need pickle, which is refused
        raise _bad(f"member {name}: not a plain numeric array ({exc})") from None
    if not isinstance(arr, np.ndarray) or arr.dtype != want or list(arr.shape) != shape:
        raise _bad(f"member {name}: dtype/shape do not match the manifest")
    return np.ascontiguousarray(arr)
