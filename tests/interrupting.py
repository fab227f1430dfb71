"""SIGINT into a call running in a new interpreter: the one helper of the Ctrl-C tests
(test_engine_cancel.py, test_hostile_inputs.py)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


@dataclass
class Interrupted:
    code: int
    output: str
    took: float
    """Seconds from the signal to the interpreter's exit."""
    seen: Any
    """What ``before_signal`` returned."""


def interrupt(
    prelude: str,
    call: str,
    after: float = 1.0,
    before_signal: Callable[[subprocess.Popen[str]], Any] | None = None,
) -> Interrupted:
    """Runs ``call`` after ``prelude`` in a new interpreter and sends it SIGINT
    ``after`` s into the call (``before_signal(child)`` runs just before). The script
    prints "caught KeyboardInterrupt" and exits 3 if the call raised it."""
    script = prelude + textwrap.dedent(f"""
        print("calling", flush=True)
        try:
            {call}
        except KeyboardInterrupt:
            print("caught KeyboardInterrupt", flush=True)
            sys.exit(3)
        print("finished", flush=True)
        """)
    child = subprocess.Popen(
        [sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    try:
        assert child.stdout is not None
        line = child.stdout.readline()
        assert line.strip() == "calling", line + child.stdout.read()
        time.sleep(after)
        assert child.poll() is None, "the call ended before the signal: " + child.stdout.read()
        seen = before_signal(child) if before_signal is not None else None
        os.kill(child.pid, signal.SIGINT)
        sent = time.monotonic()
        rest, _ = child.communicate(timeout=30)
        return Interrupted(child.returncode, rest, time.monotonic() - sent, seen)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
