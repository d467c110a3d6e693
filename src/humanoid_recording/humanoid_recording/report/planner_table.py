"""The planner's Table III: KD and AAKD solve times of scripts/dev/bench_planner.py records beside
the paper's (markdown and HTML).
"""

from __future__ import annotations

import html
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from humanoid_recording.report.page import CSS

# Table III of the paper: planner solve time, s, (KD, AAKD).
PAPER_TABLE_III = {
    'spin180': (4.09, 4.67), 'forward_jump': (2.43, 3.10), 'lateral_jump': (2.98, 3.24),
    'frontflip': (3.35, 5.29), 'backflip': (6.51, 8.77),
}

@dataclass
class TableRow:
    """One motion of Table III: this machine's KD / AAKD figures and the paper's times."""

    motion: str
    kd: dict | None
    aakd: dict | None
    paper: tuple[float, float] | None
    aakd_warm: dict | None = None     # a neighbouring request started from this one's solution

    @property
    def overhead_percent(self) -> float | None:
        """AAKD solve time over KD's, % (None without both)."""
        if not self.kd or not self.aakd or not self.kd['solve_time_s']:
            return None
        return 100.0 * (self.aakd['solve_time_s'] / self.kd['solve_time_s'] - 1.0)


def planner_table(records: list[dict]) -> list[TableRow]:
    """Rows of Table III from bench_planner records (repeats: median time, worst ratio). KD and
    AAKD are the cold solves (records without 'start' are cold); warm AAKD solves are apart."""
    grouped: dict[tuple[str, str, str], list[dict]] = {}
    motions: list[str] = []
    for record in records:
        motion, mode = str(record['motion']), str(record['mode']).lower()
        start = str(record.get('start', 'cold')).lower()
        grouped.setdefault((motion, mode, start), []).append(record)
        if motion not in motions:
            motions.append(motion)

    def merge(group: list[dict] | None) -> dict | None:
        if not group:
            return None
        return {'solve_time_s': float(np.median([r['solve_time_s'] for r in group])),
                'iterations': int(np.median([r.get('iterations', 0) for r in group])),
                'max_torque_ratio': float(max(r.get('max_torque_ratio', float('nan'))
                                              for r in group)),
                'success': all(bool(r.get('success')) for r in group), 'count': len(group)}
    return [TableRow(m, merge(grouped.get((m, 'kd', 'cold'))),
                     merge(grouped.get((m, 'aakd', 'cold'))), PAPER_TABLE_III.get(m),
                     merge(grouped.get((m, 'aakd', 'warm')))) for m in motions]


_TABLE_HEAD = ('motion', 'KD s', 'AAKD s', 'AAKD overhead %', 'KD iter', 'AAKD iter',
               'KD max τ/limit', 'AAKD max τ/limit', 'AAKD warm s (iter)', 'paper KD s',
               'paper AAKD s', 'paper overhead %')


def _table_cells(row: TableRow) -> list[str]:
    def cell(entry, key, fmt):
        if entry is None:
            return '-'
        text = format(entry[key], fmt)
        return text if entry['success'] else text + ' (failed)'
    overhead = row.overhead_percent
    return [row.motion, cell(row.kd, 'solve_time_s', '.2f'), cell(row.aakd, 'solve_time_s', '.2f'),
            f'{overhead:+.0f}' if overhead is not None else '-',
            cell(row.kd, 'iterations', 'd'), cell(row.aakd, 'iterations', 'd'),
            cell(row.kd, 'max_torque_ratio', '.2f'), cell(row.aakd, 'max_torque_ratio', '.2f'),
            (cell(row.aakd_warm, 'solve_time_s', '.2f') + f' ({row.aakd_warm["iterations"]})'
             if row.aakd_warm else '-'),
            f'{row.paper[0]:.2f}' if row.paper else '-', f'{row.paper[1]:.2f}' if row.paper
            else '-', f'{100.0 * (row.paper[1] / row.paper[0] - 1.0):+.0f}' if row.paper else '-']


_TABLE_NOTE = ('Solve time: IPOPT wall time of one cold solve (from the reference) of the '
               'built problem, its torque cut rounds included '
               '(scripts/dev/bench_planner.py); warm: a neighbouring request (the parameter '
               '5 % of its range away) started from that solution. max τ/limit: worst |τ| / '
               'actuator limit over knots and joints by the exact check (> 1: the plan asks '
               'for more than the actuators give). Paper: Table III. Times depend on the '
               'machine.')


def planner_table_markdown(rows: list[TableRow]) -> str:
    """Table III as markdown."""
    lines = ['# Planner benchmark (Table III)', '',
             '| ' + ' | '.join(_TABLE_HEAD) + ' |', '|' + '---|' * len(_TABLE_HEAD)]
    lines += ['| ' + ' | '.join(_table_cells(row)) + ' |' for row in rows]
    return '\n'.join(lines + ['', _TABLE_NOTE, ''])


def planner_table_html(rows: list[TableRow]) -> str:
    """Table III as a stand-alone HTML page."""
    head = ''.join(f'<th>{html.escape(h)}</th>' for h in _TABLE_HEAD)
    body = ''.join('<tr>' + ''.join(f'<td>{html.escape(c)}</td>' for c in _table_cells(row))
                   + '</tr>' for row in rows)
    return ('<!DOCTYPE html><html><head><meta charset="utf-8"><title>Table III</title>'
            f'<style>{CSS}</style></head><body><h1>Planner benchmark (Table III)</h1>'
            f'<table><tr>{head}</tr>{body}</table><p>{html.escape(_TABLE_NOTE)}</p>'
            '</body></html>\n')


def write_planner_table(json_path, out_dir) -> dict[str, Path]:
    """Read bench_planner's JSON records and write table.md and table.html into out_dir.

    :raises ValueError: when the file is not a list of benchmark records.
    """
    try:
        with open(json_path, encoding='utf-8') as stream:
            records = json.load(stream)
    except (OSError, ValueError) as error:
        raise ValueError(f'{json_path}: cannot read benchmark records: {error}') from None
    if isinstance(records, dict) and 'records' in records:
        records = records['records']
    if not isinstance(records, list) or not all(
            isinstance(r, dict) and {'motion', 'mode', 'solve_time_s'} <= set(r)
            for r in records):
        raise ValueError(f'{json_path}: expected a list of records with motion, mode, '
                         'solve_time_s (scripts/dev/bench_planner.py --json)')
    rows = planner_table(records)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'table.md').write_text(planner_table_markdown(rows), encoding='utf-8')
    (out / 'table.html').write_text(planner_table_html(rows), encoding='utf-8')
    return {'table.md': out / 'table.md', 'table.html': out / 'table.html'}
