"""Ed25519 signatures of validation records (`mtaps validate --sign-key`, `mtaps gateway
--trust`, `mtaps keygen`), with the `cryptography` package.

The signature is detached: RECORD.sig beside RECORD holds one line, the base64 of the 64-byte
Ed25519 signature over the record file's exact bytes. The record stays plain JSON; any edit
of it after signing (one byte, re-indenting) breaks the signature. Keys are PEM files: the
private key PKCS#8 unencrypted (0600), the public key SubjectPublicKeyInfo, as `mtaps keygen`
or `openssl genpkey -algorithm ed25519` / `openssl pkey -pubout` write them.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import os
from pathlib import Path

from gateway.record_io import RecordError, read_capped

SIGNATURE_SUFFIX = ".sig"
PRIVATE_NAME = "mtaps-record-key.pem"
PUBLIC_NAME = "mtaps-record-key.pub"
_MAX_KEY_BYTES = 64 << 10
_MAX_SIG_BYTES = 4 << 10


def signature_path(record_path: Path | str) -> Path:
    """Where a record's detached signature is: RECORD.sig."""
    record_path = Path(record_path)
    return record_path.with_name(record_path.name + SIGNATURE_SUFFIX)


def fingerprint(public_key: object) -> str:
    """A short name of a public key: the first 16 hex digits of the sha256 of its raw bytes."""
    from cryptography.hazmat.primitives import serialization

    raw = public_key.public_bytes(  # type: ignore[attr-defined]
        serialization.Encoding.Raw, serialization.PublicFormat.Raw
    )
    return hashlib.sha256(raw).hexdigest()[:16]


def load_private_key(path: Path | str) -> object:
    """An Ed25519 private key from a PEM file; RecordError naming the file otherwise."""
    from cryptography.exceptions import UnsupportedAlgorithm
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    data = read_capped(path, _MAX_KEY_BYTES, "signing key")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except TypeError:
        raise RecordError(f"{path}: the signing key is encrypted (not supported)") from None
    except (ValueError, UnsupportedAlgorithm):
        raise RecordError(f"{path}: not a PEM private key") from None
    if not isinstance(key, Ed25519PrivateKey):
        raise RecordError(f"{path}: not an Ed25519 private key ({type(key).__name__})")
    return key


def load_public_key(path: Path | str) -> object:
    """An Ed25519 public key from a PEM file; RecordError naming the file otherwise."""
    from cryptography.exceptions import UnsupportedAlgorithm
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

    data = read_capped(path, _MAX_KEY_BYTES, "trusted public key")
    try:
        key = serialization.load_pem_public_key(data)
    except (ValueError, UnsupportedAlgorithm):
        raise RecordError(f"{path}: not a PEM public key") from None
    if not isinstance(key, Ed25519PublicKey):
        raise RecordError(f"{path}: not an Ed25519 public key ({type(key).__name__})")
    return key


def sign(data: bytes, key: object) -> bytes:
    """The signature file's content for `data`: base64 of the Ed25519 signature, one line.
    `key`: a PEM file's path or a key load_private_key returned."""
    if isinstance(key, str | os.PathLike):
        key = load_private_key(key)
    return base64.b64encode(key.sign(data)) + b"\n"  # type: ignore[attr-defined]


def verify(data: bytes, record_path: Path | str, trust: Path | str) -> str:
    """Check that RECORD.sig is a signature of `data` (the record's bytes, as read) by the
    key in `trust`; its fingerprint if so, RecordError with one line otherwise."""
    from cryptography.exceptions import InvalidSignature

    key = load_public_key(trust)
    sig_path = signature_path(record_path)
    if not os.path.lexists(sig_path):
        raise RecordError(
            f"{record_path}: not signed (no {sig_path.name}), and --trust {trust} requires a "
            "signature (sign with `mtaps validate --sign-key`)"
        )
    text = read_capped(sig_path, _MAX_SIG_BYTES, "record signature")
    try:
        signature = base64.b64decode(text.strip(), validate=True)
    except (binascii.Error, ValueError):
        signature = b""
    if len(signature) != 64:
        raise RecordError(f"{sig_path}: malformed signature (not base64 of 64 bytes)")
    try:
        key.verify(signature, data)  # type: ignore[attr-defined]
    except InvalidSignature:
        raise RecordError(
            f"{record_path}: signature {sig_path.name} does not verify with the trusted key "
            f"{trust} ({fingerprint(key)}): signed by another key, or the record was edited "
            "after signing"
        ) from None
    return fingerprint(key)


def keygen(folder: Path | str) -> tuple[Path, Path]:
    """A new Ed25519 key pair in `folder`: PRIVATE_NAME (0600) and PUBLIC_NAME. Refuses to
    overwrite an existing key (OSError)."""
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    private, public = folder / PRIVATE_NAME, folder / PUBLIC_NAME
    for path in (private, public):
        if os.path.lexists(path):
            raise FileExistsError(f"{path} exists (not overwritten)")
    key = Ed25519PrivateKey.generate()
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    fd = os.open(private, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    public.write_bytes(
        key.public_key().public_bytes(
            serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
        )
    )
    return private, public
