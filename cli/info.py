"""`pafart info`."""

from __future__ import annotations

import json
from pathlib import Path

import click

from pafart_tools.logio.describe import describe_log


@click.command("info")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info_command(log: Path, as_json: bool) -> None:
    """Describe LOG: format, duration, topics, metadata, trials and world changes."""
    d = describe_log(log)
    if as_json:
        click.echo(json.dumps({
            "path": str(d.path), "format_version": d.format_version,
            "duration_s": d.duration_s,
            "topics": [{"topic": t.topic, "type": t.type, "count": t.count,
                        "rate_hz": d.rate_hz(t)} for t in d.topics],
            "metadata": d.metadata, "trials": d.trials, "changes": d.changes,
        }, indent=2))
        return
    click.echo(f"{d.path}  (log format {d.format_version}, {d.duration_s:.1f} s)")
    click.echo("\ntopics:")
    width = max((len(t.topic) for t in d.topics), default=5)
    for t in d.topics:
        click.echo(f"  {t.topic:<{width}}  {t.type:<38} {t.count:>8} msgs  "
                   f"{d.rate_hz(t):7.2f} Hz")
    click.echo("\nmetadata:")
    for key, value in d.metadata.items():
        if key == "trials":
            continue
        text = value if isinstance(value, str) else json.dumps(value)
        click.echo(f"  {key}: {text if len(text) <= 90 else text[:87] + '...'}")
    if d.trials:
        click.echo("\ntrials:")
        for t in d.trials:
            click.echo(f"  {t.get('trial')}: {t.get('t_start', 0):8.1f} s - "
                       f"{t.get('t_end', float('nan')):8.1f} s  path "
                       f"{t.get('path_length', float('nan')):6.2f} m  stuck "
                       f"{t.get('stuck_count', 0)}  {'ok' if t.get('success') else 'FAILED'}")
    if d.changes:
        click.echo("\nworld changes:")
        for ch in d.changes:
            parts = [f"remove {', '.join(ch['removed'])}"] if ch.get("removed") else []
            if ch.get("added"):
                parts.append(f"add {', '.join(ch['added'])}")
            click.echo(f"  {ch['t']:8.1f} s  {'; '.join(parts)}")
