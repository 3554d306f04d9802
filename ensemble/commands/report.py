"""``rotor-ensemble report``: figures, the interactive atlas and an HTML index for a run
folder; ``--serve`` shows them from a local web server."""

from __future__ import annotations

import argparse

HELP = "write the figures, atlas.html and index.html of a run folder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder written by 'run'")
    p.add_argument("--serve", action="store_true",
                   help="then serve the folder on this machine (127.0.0.1) until Ctrl-C; "
                        "the pages open from the folder without it as well")
    p.add_argument("--port", type=int, default=8000, help="port of --serve (0: any free)")


def run(args: argparse.Namespace) -> int:
    import os

    from ..study.contents import report_tables

    tables = report_tables(args.run_dir)
    if (os.cpu_count() or 1) > 1:  # the figures drawn by two processes
        from ..report import write_report_with
        from ..study.workers import process_pool

        with process_pool(1) as helper:
            print(write_report_with(helper, args.run_dir, tables))
    else:
        from ..report import write_report

        print(write_report(args.run_dir, tables))
    if args.serve:
        serve(args.run_dir, args.port)
    return 0


def serve(folder, port: int, ready=None) -> None:
    """Serve ``folder`` on 127.0.0.1:``port`` until interrupted (or ``shutdown()`` of the
    server handed to ``ready``, as a test does)."""
    import functools
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    handler = functools.partial(SimpleHTTPRequestHandler, directory=str(folder))
    with ThreadingHTTPServer(("127.0.0.1", port), handler) as httpd:
        host, bound = httpd.server_address[:2]
        print(f"serving {folder}: http://{host}:{bound}/atlas.html (Ctrl-C stops)", flush=True)
        if ready is not None:
            ready(httpd)
        try:
            httpd.serve_forever()
        except KeyboardInterrupt:
            print("stopped")
