"""``summary.json`` of a graph run, from its bag, the plant's own record of the end and the processes' statuses.

Exit status of a run (``summary.json`` ``exit_code``): 0 finished; 2 a node refused its parameters; 3 limit; 4
peers missing or the ROS domain held by another experiment; 5 watchdog, a lost or hung node; 6 SIGINT/SIGTERM;
7 the table target; 8 finished but the bag misses messages (``status: incomplete``).
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

from metrics.analysis import read_run, summarize
from metrics.errors import BagError
from shake_table_experiment.choices import DT

#: The plant's record of how the run ended, beside the bag (``table_plant`` parameter ``end_file``).
END_FILE = 'plant_end.json'


def _from_the_plants_end(summary: dict, end: dict | None) -> None:
    """What only the plant's end record knows, into ``summary``: ``warmup`` (per answering node: its late answers,
    its longest run in time) and ``clock_cpu`` (the CPU the plant's clock was pinned to, parameter ``clock_cpu``)."""
    if end is None:
        return
    if end.get('warmup'):
        summary['warmup'] = end['warmup']
    if end.get('clock_cpu') is not None:
        summary['clock_cpu'] = end['clock_cpu']


def _plant_end(path: Path) -> dict | None:
    """The plant's record of the end of the run (``END_FILE``), or None."""
    try:
        end = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return end if end.get('state') in ('finished', 'aborted') else None


def holds_states(bag: Path) -> bool:
    """True when the bag holds at least one table state (the table moved)."""
    try:
        state = read_run(bag).state
        return state is not None and state.steps.size > 0
    except BagError:
        return False


def run_exit_code(summary: dict, codes: dict[str, int], plant: str) -> int:
    """The exit status of a run (module docstring) from its summary and the exit status of its processes."""
    status = summary.get('status')
    if status == 'finished':
        return 0
    if status == 'incomplete':
        return 8
    if summary.get('launcher_exit_code'):
        return int(summary['launcher_exit_code'])
    code = codes.get(plant, 0)
    return code if code > 0 else 5


def summarize_run(bag: Path, codes: dict[str, int], supervision=None) -> dict:
    """summary.json of a run from its bag, recovering the bag first when the recorder died before finalising it.

    The status is the bag's (``finished``, ``incomplete`` when a message is missing, or ``aborted`` with the
    plant's reason); a run whose recorder died, whose plant ended without a final status, or in which the
    supervisor saw a node fail, is reported ``aborted`` with what is known. Processes the supervisor had to stop
    after the end are named (``stopped_by_launcher``, and a warning).
    """
    fault = supervision.fault if supervision is not None else ''
    if not bag.exists():
        end = _plant_end(bag.parent / END_FILE)
        out = {'status': 'aborted', 'steps': 0,
               'reason': fault or (end['reason'] if end else f'no bag was written (exit codes {codes})')}
        _from_the_plants_end(out, end)         # a run refused by its warm-up: how each node did
        if supervision is not None and supervision.exit_code:
            out['launcher_exit_code'] = supervision.exit_code
        return out
    recovered = None
    if not (bag / 'metadata.yaml').exists():
        from metrics.recovery import recover_bag
        try:
            report = recover_bag(bag)
        except BagError as err:
            # what the plant said of the end: its own record, or its status as the launcher heard it (a full disk
            # keeps the plant from writing its record)
            end = _plant_end(bag.parent / END_FILE)
            said = end['reason'] if end else (supervision.reason if supervision is not None else '')
            return {'status': 'aborted', 'steps': end['step'] if end else (supervision.step if supervision else 0),
                    'reason': (f'{said}; ' if said else '')
                    + f'the recorder ended without finalising {bag}, and it could not be recovered: {err}'
                    + (f'; {fault}' if fault else ''), 'bag_unrecovered': str(bag)}
        recovered = {'messages': report.messages, 'chunks': report.chunks,
                     'truncated_bytes': report.truncated_bytes, 'original': str(bag) + '.killed'}
    summary = summarize(read_run(bag), DT)
    warnings = summary.setdefault('warnings', [])
    end = _plant_end(bag.parent / END_FILE)
    warnings.extend(end.get('warnings', []) if end else [])      # the plant's (a limit that guards nothing)
    _from_the_plants_end(summary, end)
    if end is not None and summary['status'] not in ('finished', 'aborted', 'incomplete'):
        # The plant ended the run but its status never reached the recorder (it ended before it was discovered,
        # or the recorder died): the plant's own record of the end.
        summary.update({'status': end['state'], 'reason': end['reason'], 'steps': summary['steps'] or end['step']})
    if recovered is not None:
        summary['bag_recovered'] = recovered
    recorder = codes.get('recorder', codes.get('metrics'))
    stopped = supervision.stopped if supervision is not None else {}
    if recorder is not None and recorder < 0 and not any(n in stopped for n in ('recorder', 'metrics')):
        summary['status'] = 'aborted'
        summary['reason'] = (f'recorder killed by {signal.Signals(-recorder).name}; the bag was recovered up to '
                             f'its last flush (step {summary["steps"]})'
                             + (f'; the run: {summary["reason"]}' if summary.get('reason') else ''))
    elif fault:
        summary['reason'] = fault + (f"; the run: {summary['reason']}" if summary.get('reason') else '')
        summary['status'] = 'aborted'
    elif summary['status'] not in ('finished', 'aborted', 'incomplete'):
        summary['reason'] = f'the run ended in state {summary["status"]!r} (exit codes {codes})'
        summary['status'] = 'aborted'
    if supervision is not None and supervision.exit_code:
        summary['launcher_exit_code'] = supervision.exit_code
    if summary['status'] == 'finished':
        for name, code in codes.items():
            if code != 0 and name not in stopped:
                warnings.append(f'{name} exited with status {code} after the run had finished (its log: '
                                f'logs/{name}.log)')
    if stopped:
        summary['stopped_by_launcher'] = dict(stopped)
        warnings.append('stopped by the launcher: ' + '; '.join(f'{n} ({why})' for n, why in stopped.items()))
    if recovered is not None and summary['status'] == 'finished':
        warnings.append(f'the bag was recovered from its flushed chunks ({recovered["messages"]} messages)')
    return summary
