"""``python -m deploy.secure init --out DIR``: a robot's CA, certificates and per-role credentials.

    python -m deploy.secure init --out secrets/robot1
    python -m deploy.secure init --out secrets/robot1 --host robot1.local --host 192.168.1.20 \\
        --listen tls/0.0.0.0:7447
    humanfollow up sim --secure secrets/robot1          # the launcher uses the bundle
    python -m deploy.secure roles                       # what each role may do

``--host`` names the host names and addresses other machines reach the router by (clients check
the certificate's names: connect with one of them); the certificate is valid for localhost,
127.0.0.1 and ::1 too. The first is the one the role configs connect to (the launcher and
HF_ZENOH_CONNECT override it). Exit code 2: the output folder is not empty
(``--force`` replaces) or an argument is wrong.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from deploy.secure.bundle import DEFAULT_HOSTS, BundleError, BundleRequest, make_bundle
from deploy.secure.roles import markdown_table


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m deploy.secure", description=__doc__.split("\n\n")[0])
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    init = commands.add_parser("init", help="write the CA, certificates and credentials of a robot")
    init.add_argument("--out", type=Path, required=True, help="output folder (created; must be empty)")
    init.add_argument("--robot-id", default="robot1", help="the robot namespace the ACL covers")
    init.add_argument("--host", action="append", default=[], metavar="NAME",
                      help="the router's host name or address for other machines (repeat; localhost always)")
    init.add_argument("--listen", default="tls/127.0.0.1:7447", metavar="ENDPOINT",
                      help="router endpoint (default tls/127.0.0.1:7447; tls/0.0.0.0:7447 for other machines)")
    init.add_argument("--install-dir", type=Path, default=None, metavar="DIR",
                      help="where the folder will be at run time (paths in the configs; default --out)")
    init.add_argument("--force", action="store_true", help="replace the files of a non-empty --out")
    commands.add_parser("roles", help="print what each role may put, read, answer and ask (markdown)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "roles":
        print(markdown_table(), end="")
        return 0
    if not args.listen.startswith("tls/"):
        print(f"--listen {args.listen}: the secure router listens on tls/ endpoints only", file=sys.stderr)
        return 2
    request = BundleRequest(out=args.out, robot_id=args.robot_id, hosts=tuple(args.host) or DEFAULT_HOSTS,
                            listen=args.listen, install_dir=args.install_dir, force=args.force)
    try:
        passwords = make_bundle(request)
    except (BundleError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}: CA, router (listens on {args.listen}) and {len(passwords)} roles: "
          f"{', '.join(passwords)}")
    print(f"keep {args.out / 'ca-key.pem'} offline; give each machine only its role's folder")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
