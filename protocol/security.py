"""CurveZMQ for links that leave the machine: encrypted, and only listed simulators get in.

Loopback needs no keys. Any other bind address requires CURVE: the learner holds a secret
certificate, every simulator holds its own, and the learner's ZAP handler (pyzmq's
ThreadAuthenticator) admits only simulators whose public certificate lies in an allow-list
folder. Certificates are the Z85 text files that `tether keys` writes (zmq.auth's format).
"""

from __future__ import annotations

from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator


class CertificateError(ValueError):
    """A certificate file that is missing or unusable; the message names it."""


def make_certificate(folder: str | Path, name: str) -> tuple[Path, Path]:
    """Write NAME.key (public, share it) and NAME.key_secret (keep it) into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    public, secret = zmq.auth.create_certificates(str(folder), name)
    Path(secret).chmod(0o600)
    return Path(public), Path(secret)


def load_keys(path: str | Path, need_secret: bool) -> tuple[bytes, bytes | None]:
    """(public, secret) from a certificate file; the secret is required when ``need_secret``."""
    path = Path(path)
    try:
        public, secret = zmq.auth.load_certificate(str(path))
    except (OSError, ValueError) as err:
        raise CertificateError(f"{path}: not a readable CURVE certificate ({err})") from None
    if need_secret and not secret:
        raise CertificateError(f"{path}: holds no secret key (use the .key_secret file)")
    return public, secret


def secure_server(socket: zmq.Socket, secret_certificate: str | Path,
                  allowed_clients: str | Path) -> ThreadAuthenticator:
    """Make ``socket`` a CURVE server that admits only the listed clients; returns the
    authenticator, which must be stopped when the socket closes."""
    folder = Path(allowed_clients)
    if not folder.is_dir() or not any(folder.glob("*.key")):
        raise CertificateError(f"{folder}: no simulator public certificates (*.key) to allow")
    public, secret = load_keys(secret_certificate, need_secret=True)
    authenticator = ThreadAuthenticator(socket.context)
    authenticator.start()
    authenticator.configure_curve(domain="*", location=str(folder))
    socket.curve_secretkey = secret
    socket.curve_publickey = public
    socket.curve_server = True
    return authenticator


def secure_client(socket: zmq.Socket, server_certificate: str | Path,
                  secret_certificate: str | Path) -> None:
    """Make ``socket`` a CURVE client of the server whose public certificate is given."""
    server_public, _ = load_keys(server_certificate, need_secret=False)
    public, secret = load_keys(secret_certificate, need_secret=True)
    socket.curve_secretkey = secret
    socket.curve_publickey = public
    socket.curve_serverkey = server_public
