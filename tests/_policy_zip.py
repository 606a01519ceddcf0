"""Taking a policy file apart and zipping it back edited: the hostile-file tests' tool."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile


def members_of(data: bytes) -> dict[str, bytes]:
    """Every member of a zip, by name."""
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {i.filename: zf.read(i.filename) for i in zf.infolist()}


def rezip(members: dict[str, bytes], header=None, rehash=()) -> bytes:
    """The zip of ``members`` with ``policy.json`` edited by ``header(dict)`` and the manifest's
    SHA-256 of the members ``rehash`` updated to their (replaced) contents."""
    members = dict(members)
    head = json.loads(members["policy.json"])
    for name in rehash:
        head["arrays"][name]["sha256"] = hashlib.sha256(members[name]).hexdigest()
    if header is not None:
        header(head)
    members["policy.json"] = json.dumps(head).encode()
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        for name, raw in members.items():
            zf.writestr(name, raw)
    return out.getvalue()
