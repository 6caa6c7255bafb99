"""``python -m cosim app``: the tuning page on an embedded Bokeh server.

The server listens on 127.0.0.1 unless ``--host`` says otherwise; any other address gets a
warning (``host_warning``): whoever reaches the page can make the machine run simulations. Each
page runs one simulation at a time (``cosim.app.runner``), ``--max-parallel`` caps those of
all pages together, and ``--max-pages`` the pages open at once.
"""
from __future__ import annotations

import ipaddress
import socket
import sys
import threading
from pathlib import Path

from . import knobs as K

LOOPBACK = "127.0.0.1"
DEFAULT_PORT = 5006


def add_parser(sub) -> None:
    """The ``app`` sub-command of ``python -m cosim``."""
    from system.wiring import given_path
    p = sub.add_parser("app", help="the tuning page: a local web page that re-runs an experiment as "
                                   "you move its knobs")
    p.add_argument("--fmus", type=given_path, default=Path("build/fmus/native"),
                   help="folder of the FMUs (default: build/fmus/native, the native FMUs; build with "
                        "python -m build_fmu)")
    p.add_argument("--host", default=LOOPBACK,
                   help=f"address to listen on (default {LOOPBACK}: this machine only)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0: any free one)")
    p.add_argument("--out", type=given_path, default=Path("results/app"),
                   help="where the page's save button writes (default: results/app)")
    p.add_argument("--experiment", default="fig11", help="the experiment a new page opens with (default fig11)")
    p.add_argument("--max-parallel", type=int, default=1,
                   help="simulations running at once, all pages together (default 1)")
    p.add_argument("--max-pages", type=int, default=8,
                   help="pages open at once; a further one is told to wait (default 8)")
    p.add_argument("--allow-origin", action="append", default=[], metavar="HOST[:PORT]",
                   help="a further origin the page may be loaded from (behind a proxy; repeatable)")


def is_loopback(host: str) -> bool:
    """Whether ``host`` names this machine only (127.0.0.0/8, ::1, "localhost")."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def origin_hosts(host: str) -> list[str]:
    """The host names a page served on ``host`` is loaded from (its websocket's allowed origins).

    A loopback address: itself and "localhost"; an address of every interface (0.0.0.0, ::):
    this machine's name, its full name and the loopback names; any other: itself.
    """
    if is_loopback(host):
        return [host, "localhost"] if host != "localhost" else ["localhost", LOOPBACK]
    if host in ("0.0.0.0", "::", ""):
        names = [socket.gethostname(), socket.getfqdn(), LOOPBACK, "localhost"]
        return list(dict.fromkeys(n for n in names if n))
    return [host]


def host_warning(host: str) -> str | None:
    """The warning for listening on ``host`` (None on a loopback address)."""
    if is_loopback(host):
        return None
    return (f"cosim app: WARNING: listening on {host}, not on {LOOPBACK}: anyone who can reach this "
            "address can open the page and make this machine run simulations (one at a time per page, "
            "values checked against the FMUs' ranges). Use --host only on a network you trust.")


def make_server(fmu_dir, host: str = LOOPBACK, port: int = DEFAULT_PORT, out_dir=Path("results/app"),
                experiment: str = "fig11", max_parallel: int = 1, origins=(), max_pages: int = 8):
    """A started (not yet serving) ``bokeh.server.server.Server`` of the tuning page.

    Parameters
    ----------
    fmu_dir : path
        The FMUs.
    host, port : str, int
        Where to listen (port 0: a free one; ``server.port`` then says which).
    out_dir : path
        Where the save button writes.
    experiment : str
        A key of ``cosim.paper.experiments.EXPERIMENTS``.
    max_parallel : int
        Simulations at once across the pages (>= 1).
    origins : iterable of str
        Further websocket origins to allow.
    max_pages : int
        Pages open at once (a further one gets a note instead).
    """
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from cosim.paper.experiments import EXPERIMENTS

    from .page import AppConfig, PageLimit, make_page
    if experiment not in EXPERIMENTS:
        raise ValueError(f"no experiment {experiment!r}; see python -m cosim list")
    if max_parallel < 1 or max_pages < 1:
        raise ValueError(f"--max-parallel and --max-pages must be >= 1, got {max_parallel}, {max_pages}")
    config = AppConfig(Path(fmu_dir).resolve(), Path(out_dir).resolve(), experiment,
                       threading.BoundedSemaphore(max_parallel), K.knobs_for(fmu_dir))
    if port == 0:       # a free port, known before the server starts, so that its origin is allowed
        with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
            probe.bind((host, 0))
            port = probe.getsockname()[1]
    allowed = [f"{h}:{port}" for h in origin_hosts(host)] + list(origins)
    pages = PageLimit(max_pages)
    app = Application(FunctionHandler(lambda doc: make_page(doc, config, pages)))
    server = Server({"/": app}, port=port, address=host, allow_websocket_origin=allowed,
                    unused_session_lifetime_milliseconds=60_000, check_unused_sessions_milliseconds=10_000)
    server.start()
    return server


def main(args) -> int:
    """``python -m cosim app``: serve the page until interrupted; returns the exit status."""
    from cosim.__main__ import USAGE
    from system.wiring import fmus_not_found
    not_found = fmus_not_found(args.fmus)
    if not_found:
        print(f"cosim app: {not_found}", file=sys.stderr)
        return USAGE
    warning = host_warning(args.host)
    if warning:
        print(warning, file=sys.stderr)
    try:
        server = make_server(args.fmus, args.host, args.port, args.out, args.experiment, args.max_parallel,
                             args.allow_origin, args.max_pages)
    except (ValueError, OSError) as err:
        print(f"cosim app: {err}", file=sys.stderr)
        return USAGE
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"cosim app: the tuning page is at http://{host}:{server.port}/ (Ctrl-C stops it)", flush=True)
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()
    return 0
