"""What ``dill serve`` prints on stderr: the line saying where it serves (and the warning of a non-loopback
address), then one timestamped line per event of the server."""

from __future__ import annotations

import time
from typing import Callable

from dill_cli.console import console
from dill_cli.remote.server import LOOPBACK


def on_ready(policy: str, host: str) -> Callable:
    """The ``on_ready`` callback of :func:`dill_cli.remote.server.run_serve`."""
    def ready(server) -> None:
        m = server.metadata
        console.print(f"serving {policy} on {server.url}  (openpi protocol, dill_protocol {m['dill_protocol']}, "
                      f"images {m.get('image_resolution', 'any')}px, replan_every {m.get('replan_every', '-')}); "
                      f"Ctrl-C stops", highlight=False, soft_wrap=True)
        if host not in LOOPBACK:
            console.print(f"[bold yellow]warning:[/] listening on {host}: reachable from other machines, "
                          f"without authentication", highlight=False)

    return ready


def log(line: str) -> None:
    """The ``log`` callback of :func:`dill_cli.remote.server.run_serve`."""
    console.print(f"[dim]{time.strftime('%H:%M:%S')}[/] {line}", highlight=False, soft_wrap=True)
