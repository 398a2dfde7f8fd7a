"""`pafart info`."""

from __future__ import annotations

import json
from pathlib import Path

import click

from pafart_tools.errors import NotAPafartLog
from pafart_tools.logio.describe import McapDescription, describe_log, describe_mcap


@click.command("info")
@click.argument("log", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="Print the description as JSON.")
def info_command(log: Path, as_json: bool) -> None:
    """Describe LOG: format, duration, topics, metadata, trials and world changes.

    An MCAP file that pafart did not write is described as `mcap info` would (topics, types,
    counts, rates, chunks, compression), with how to import it.
    """
    try:
        d = describe_log(log)
    except NotAPafartLog:
        _foreign(describe_mcap(log), as_json)
        return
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


def _foreign(d: McapDescription, as_json: bool) -> None:
    if as_json:
        click.echo(json.dumps({
            "path": str(d.path), "pafart_log": False, "profile": d.profile,
            "library": d.library, "duration_s": d.duration_s, "indexed": d.indexed,
            "chunks": d.chunks, "compression": d.compression, "attachments": d.attachments,
            "metadata": d.metadata, "import_hint": d.import_hint,
            "topics": [{"topic": ch.topic, "type": ch.type, "encoding": ch.message_encoding,
                        "schema_encoding": ch.schema_encoding, "count": ch.count,
                        "rate_hz": d.rate_hz(ch)} for ch in d.channels],
        }, indent=2))
        return
    compression = ", ".join(f"{k or 'none'} ×{v}" for k, v in sorted(d.compression.items()))
    click.echo(f"{d.path}  (MCAP not written by pafart; profile {d.profile or '-'}, library "
               f"{d.library or '-'})")
    click.echo(f"duration: {d.duration_s:.3f} s   messages: {sum(c.count for c in d.channels)}"
               f"   chunks: {d.chunks}{f' ({compression})' if compression else ''}   "
               f"attachments: {d.attachments}   metadata: {', '.join(d.metadata) or '-'}"
               + ("" if d.indexed else "   (no summary: counted by reading it through)"))
    click.echo("\ntopics:")
    width = max((len(ch.topic) for ch in d.channels), default=5)
    for ch in d.channels:
        click.echo(f"  {ch.topic:<{width}}  {ch.type or '(no schema)':<38} "
                   f"{ch.message_encoding:<8} {ch.count:>8} msgs  {d.rate_hz(ch):7.2f} Hz")
    click.echo(f"\n{d.import_hint}")
