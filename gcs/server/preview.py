"""Planning in worker processes, away from the control loop and the event loop.

Every plan the server makes (a preview, the plan a flight starts with, the plan the 3D
view shows) is computed in a worker process, never in the server's own:

- a preview (plan, per-leg report, samples, JSON) is about 90 ms of pure Python. Run in
  the server's process it would hold the interpreter lock for that long, and the 100 Hz
  control loop of a flight in the air would miss its deadlines (measured: 4 % of ticks
  late with one preview a second, none without; see docs/benchmarks.md);
- a plan is bounded in work by the mission's limits (:data:`gcs.mission.validate.LIMITS`)
  and, here, by a deadline (``timeout_s``) and a memory limit proportional to the
  machine's memory: a worker past either is killed and the request refused with the
  reason (a 422 on ``plan``), never left to run;
- a worker that dies (killed, out of memory) fails the job it had with that reason: the
  job is not resubmitted (it would kill the next worker too); a fresh worker takes the
  next one;
- a job whose client went away is cancelled (its worker killed and replaced), and closing
  the pool kills whatever is still running, so the server stops at once.

The plan a flight flies comes back pickled (the planner's solver drops its OSQP workspaces
on the way and rebuilds them on first use). Errors (MissionError, PlanningError) come
back as the exceptions they are.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import logging
import multiprocessing
import os
import pickle
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from typing import Any, TypeVar

import numpy as np
import pebble

from gcs.mission import Mission, MissionError, loads_json
from gcs.planner.plan import MissionPlan, PlanningError, plan_mission
from gcs.planner.report import SAMPLE_ARRAYS, plan_report, samples_arrays

from .storage import finite_json

_log = logging.getLogger(__name__)

T = TypeVar("T")

#: Seconds a plan may take in a worker before it is killed and refused.
DEFAULT_PLAN_TIMEOUT_S = 30.0
#: Bytes one preview sample costs at most on its way to JSON (numpy, lists, text).
_BYTES_PER_SAMPLE = 2048


def physical_memory_bytes() -> int:
    """The machine's memory (8 GB assumed where the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8 * 1024**3


def worker_memory_limit_bytes() -> int:
    """Address space a planning worker may take: half the machine, at least 2 GB (the
    interpreter, numpy, scipy and OSQP map about 1 GB before planning anything)."""
    return max(physical_memory_bytes() // 2, 2 * 1024**3)


def max_preview_samples() -> int:
    """Samples one preview may hold: a sixteenth of the machine's memory."""
    return int(physical_memory_bytes() // 16 // _BYTES_PER_SAMPLE)


def preview_document(
    mission_json: str, dt_s: float, samples: bool, fields: tuple[str, ...] | None = None
) -> bytes:
    """The preview's JSON body for a gcs-mission JSON text (validated here); ``fields``:
    the sample arrays to keep (all by default)."""
    t0 = time.perf_counter()
    # Absurd input (an altitude of 1e308 m) overflows in the geodesy before validation
    # names it: the operator needs the validator's reason, not numpy's warning.
    with np.errstate(all="ignore"):
        mission = loads_json(mission_json)
        with planning_errors():
            # A leg steeper than the climb limits, or turning tighter than the bank
            # limit, is drawn and flagged in the report's violations; starting a flight
            # refuses it (plan_checked).
            plan = plan_mission(mission, check_climb=False, check_turns=False)
            report = plan_report(plan)
            doc = None
            if samples:
                count = plan.lap_duration_s() / dt_s
                limit = max_preview_samples()
                if count > limit:
                    raise PlanningError(
                        f"a lap of {plan.lap_duration_s():.0f} s every {dt_s:g} s is "
                        f"{count:.0f} samples, more than {limit}: ask for dt_s >= "
                        f"{plan.lap_duration_s() / limit:.2f} or samples=false"
                    )
                arrays = samples_arrays(plan, dt_s=dt_s)
                if fields is not None:
                    for key in set(SAMPLE_ARRAYS) - set(fields):
                        del arrays[key]
                doc = _compact(arrays)
    report = finite_json(report)
    body = {
        "report": report,
        "samples": doc,
        "violations": report["violations"],
        "plan_ms": round((time.perf_counter() - t0) * 1e3, 3),
    }
    return json.dumps(body, allow_nan=False).encode()


def plan_document(mission_json: str) -> bytes:
    """The mission planned, pickled: what a flight or the 3D view starts from."""
    with np.errstate(all="ignore"):
        mission = loads_json(mission_json)
        with planning_errors():
            return pickle.dumps(plan_mission(mission))


@contextlib.contextmanager
def planning_errors() -> Iterator[None]:
    """Any failure to plan a mission is a PlanningError (a 422 naming the reason).

    A mission the validator lets through but the planner cannot handle (an altitude of
    1e16 m imported from a file) is the operator's input, not a server error.
    """
    try:
        yield
    except (PlanningError, MissionError):
        raise
    except MemoryError:
        raise PlanningError(
            "planning ran out of the memory a planning worker may use "
            f"({worker_memory_limit_bytes() / 1024**3:.1f} GB)"
        ) from None
    except (ValueError, ArithmeticError) as exc:
        raise PlanningError(f"{type(exc).__name__}: {exc}") from exc


def plan_checked(mission: Mission) -> MissionPlan:
    """:func:`plan_mission`, its failures as PlanningError (a leg steeper than the climb
    limits as the MissionError naming its item); the command line's and tests' way (the
    server plans in its workers)."""
    with np.errstate(all="ignore"), planning_errors():
        return plan_mission(mission)


def _compact(doc: dict[str, Any]) -> dict[str, Any]:
    """Round the sample arrays (mm, mm/s, ...): a third of the bytes, nothing lost on screen.

    Non-finite values become None (JSON has no NaN), checked on the arrays at once: a
    walk over every number (:func:`finite_json`) cost a preview 15 to 30 ms.
    """
    out = dict(doc)
    for key in SAMPLE_ARRAYS:
        if key in out:
            values = np.round(np.asarray(out[key], dtype=float), _DIGITS[key])
            finite = np.isfinite(values)
            if finite.all():
                out[key] = values.tolist()
            else:
                cells = values.astype(object)
                cells[~finite] = None
                out[key] = cells.tolist()
    # Leg numbers and kinds are ints and words: nothing to check.
    return {
        k: v if k in SAMPLE_ARRAYS or k in ("leg", "kind") else finite_json(v)
        for k, v in out.items()
    }


#: The sample arrays and the decimals they keep.
_DIGITS = {"t": 3, "p": 3, "v": 3, "a": 4, "j": 4, "kappa": 6}


def _warm_up() -> None:
    """Imports and first solver set-up happen here, not in the first operator's preview."""


def init_worker(server_pid: int, memory_limit_bytes: int) -> None:
    """Set up a worker process (planning, figures): low priority, bounded memory, gone
    when the server is."""
    # Previews are best effort, the control loop is not: on a busy machine the operating
    # system should run the flight first (the preview worker can take a whole core).
    with contextlib.suppress(OSError, AttributeError):
        os.nice(10)
    with contextlib.suppress(ImportError, ValueError, OSError):
        import resource

        # A plan that would take the machine's memory fails here with MemoryError
        # (a refusal naming the limit) instead of pushing the flight out of memory.
        resource.setrlimit(resource.RLIMIT_AS, (memory_limit_bytes, memory_limit_bytes))

    def watch_server() -> None:
        # A server killed outright (SIGKILL, a crash) cannot stop its pool: without this
        # the worker would idle forever, orphaned.
        while True:
            time.sleep(1.0)
            if os.getppid() != server_pid:
                os._exit(0)

    threading.Thread(target=watch_server, name="watch-server", daemon=True).start()


class PreviewPool:
    """Planning workers (``workers=0``: in a thread of this process, for tests only:
    no deadline can stop a thread).

    ``timeout_s`` is each job's deadline; ``is_gone`` (optional, per call) tells whether
    the client still waits, checked a few times a second.
    """

    def __init__(self, workers: int = 1, timeout_s: float = DEFAULT_PLAN_TIMEOUT_S) -> None:
        self.workers = workers
        self.timeout_s = timeout_s
        self._pool: pebble.ProcessPool | None = None
        self._closed = False

    def start(self) -> None:
        if self.workers > 0:
            # spawn, not fork: the server has threads (viser, flights) that fork would
            # copy mid-flight, locks held and all.
            self._pool = pebble.ProcessPool(
                max_workers=self.workers,
                initializer=init_worker,
                initargs=(os.getpid(), worker_memory_limit_bytes()),
                context=multiprocessing.get_context("spawn"),
            )
            self._pool.schedule(_warm_up)

    async def compute(
        self,
        mission_json: str,
        dt_s: float,
        samples: bool,
        is_gone: Callable[[], Awaitable[bool]] | None = None,
        timeout_s: float | None = None,
        fields: tuple[str, ...] | None = None,
    ) -> bytes:
        """The preview's JSON body (see :func:`preview_document`); ``timeout_s`` replaces
        the pool's deadline for this call."""
        args = (mission_json, dt_s, samples, fields)
        return await self._run(preview_document, args, is_gone, timeout_s)

    async def plan(
        self, mission_json: str, is_gone: Callable[[], Awaitable[bool]] | None = None
    ) -> MissionPlan:
        """The mission planned in a worker (see :func:`plan_document`)."""
        data = await self._run(plan_document, (mission_json,), is_gone)
        plan: MissionPlan = pickle.loads(data)  # from our own worker process
        return plan

    async def _run(
        self,
        function: Callable[..., T],
        args: tuple[Any, ...],
        is_gone: Callable[[], Awaitable[bool]] | None,
        timeout_s: float | None = None,
    ) -> T:
        if self._closed:
            raise PlanningError("the server is shutting down")
        if is_gone is not None and await is_gone():
            # Gone while its request waited (for the mission, its airframe check): the
            # plan is not made at all.
            raise PlanningError("cancelled: the client went away")
        if self._pool is None:
            return await asyncio.to_thread(function, *args)
        deadline_s = self.timeout_s if timeout_s is None else timeout_s
        future = self._pool.schedule(function, args=args, timeout=deadline_s)
        waiting = asyncio.wrap_future(future)
        try:
            while True:
                done, _ = await asyncio.wait({waiting}, timeout=0.25)
                if done:
                    break
                if is_gone is not None and await is_gone():
                    future.cancel()  # kills the worker; pebble starts another
                    raise PlanningError("cancelled: the client went away")
            return waiting.result()
        except asyncio.CancelledError:
            future.cancel()
            raise
        except concurrent.futures.TimeoutError:
            raise PlanningError(
                f"planning took longer than {deadline_s:g} s and was stopped"
            ) from None
        except pebble.ProcessExpired as exc:
            # Not resubmitted: the same job would kill the next worker too.
            _log.warning("planning worker died: %s", exc)
            raise PlanningError(
                f"the planning worker died ({exc}); out of memory or killed"
            ) from None
        except concurrent.futures.CancelledError:
            raise PlanningError("planning was cancelled (the server is stopping)") from None

    def close(self) -> None:
        """Stop now: jobs still running are killed (the server must stop within seconds)."""
        self._closed = True
        if self._pool is not None:
            self._pool.stop()
            self._pool.join(timeout=2.0)
            self._pool = None
