"""``visurf can``: ask a CAN bus what is on it, before the rig runs.

  visurf can scan                           node ids that answer, identity, NMT state
  visurf can sdo get NODE INDEX[:SUB]       read an object (0x6041, 0x1018:02)
  visurf can sdo set NODE INDEX[:SUB] VALUE write an object
  visurf can dump [-o FILE]                 the bus in candump's log format
  visurf can eds check FILE [--mode csv]    what the master needs of a drive's EDS
  visurf can pdo NODE                       the node's PDOs as configured on the device

The bus comes from a rig file (--rig, with --bus when it has several) or from
--interface/--channel/--bitrate (any python-can interface: socketcan, pcan,
kvaser, virtual...); options given override the rig file's. With --rig, NODE may
be a node's name and its EDS types the values of `sdo`. Nothing here changes a
node's NMT state; `sdo set` writes what it is told.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from canopen.sdo import SdoAbortedError, SdoCommunicationError

from visurf.drivers.canopen import (
    VALUE_TYPES,
    BusConfig,
    BusTool,
    Eds,
    NodeConfig,
    RigConfig,
    describe_pdo,
    describe_sdo_error,
    dump,
    eds_report,
    load_rig,
    parse_object,
    parse_value,
    read_eds,
    show_value,
    value_variable,
)
from visurf.errors import UsageError

from . import EXIT_FAILED, EXIT_OK
from ._args import add_command, int_at_least, number_in, output_file

#: The longest answer wait (--wait, --sdo-timeout) a command takes, s.
MAX_WAIT_S = 60.0
#: The longest --duration of a dump, s (a day; Ctrl-C ends one at any time).
MAX_DUMP_S = 86_400.0
#: The bit rates a CANopen (classical CAN) bus can have, bit/s: as in rig files.
MIN_BITRATE, MAX_BITRATE = 10_000, 1_000_000


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = add_command(
        subparsers, "can", "ask a CAN bus what is on it (scan, sdo, dump...)", __doc__
    )
    commands = parser.add_subparsers(dest="can_command", metavar="CAN_COMMAND", required=True)

    scan = commands.add_parser("scan", help="which node ids answer, with identity and NMT state")
    _bus_options(scan)
    scan.add_argument(
        "--ids", default="1-127", help="node ids to ask, e.g. 1-127 or 1,2,5-8 (1-127)"
    )
    scan.add_argument(
        "--wait",
        type=number_in(0.001, MAX_WAIT_S, "--wait"),
        default=0.3,
        metavar="S",
        help="how long answers are awaited (0.3 s)",
    )
    scan.set_defaults(func=_scan)

    sdo = commands.add_parser("sdo", help="read or write one object of a node")
    sdo_commands = sdo.add_subparsers(dest="sdo_command", metavar="get|set", required=True)
    get = sdo_commands.add_parser("get", help="read NODE's INDEX[:SUB]")
    set_ = sdo_commands.add_parser("set", help="write VALUE to NODE's INDEX[:SUB]")
    for sub in (get, set_):
        _bus_options(sub)
        sub.add_argument("node", help="node id, or a node's name in --rig")
        sub.add_argument("object", help="INDEX[:SUB] in hexadecimal, e.g. 0x6041 or 0x1018:02")
    set_.add_argument("value", help="the value (0x.. or decimal; a float for REAL types)")
    for sub in (get, set_):
        sub.add_argument("--eds", type=Path, help="the node's EDS, for the value's type")
        sub.add_argument("--type", choices=sorted(VALUE_TYPES), help="the value's type")
    get.set_defaults(func=_sdo_get)
    set_.set_defaults(func=_sdo_set)

    dump_ = commands.add_parser("dump", help="the bus in candump's log format")
    _bus_options(dump_)
    dump_.add_argument("-o", "--out", type=Path, help="write to this file (default: the terminal)")
    dump_.add_argument("--count", type=int_at_least(1, "--count"), help="stop after N frames")
    dump_.add_argument(
        "--duration",
        type=number_in(0.001, MAX_DUMP_S, "--duration"),
        metavar="S",
        help="stop after S seconds",
    )
    dump_.set_defaults(func=_dump)

    eds = commands.add_parser("eds", help="check an EDS file")
    eds_commands = eds.add_subparsers(dest="eds_command", metavar="check", required=True)
    check = eds_commands.add_parser("check", help="what the master needs and what is missing")
    check.add_argument("file", type=Path, help="the EDS file")
    check.add_argument("--mode", choices=("csv", "csp"), default="csv", help="the rig's mode")
    check.set_defaults(func=_eds_check)

    pdo = commands.add_parser("pdo", help="the node's PDOs as configured on the device")
    _bus_options(pdo)
    pdo.add_argument("node", help="node id, or a node's name in --rig")
    pdo.add_argument("--eds", type=Path, help="the node's EDS (which PDO numbers to read)")
    pdo.set_defaults(func=_pdo)


def _bus_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rig", type=Path, help="take the bus (and node names) from a rig file")
    parser.add_argument("--bus", help="which of the rig file's buses")
    parser.add_argument("-i", "--interface", help="python-can interface (socketcan, pcan, ...)")
    parser.add_argument("-c", "--channel", help="python-can channel (can0, PCAN_USBBUS1, ...)")
    parser.add_argument(
        "--bitrate",
        type=int_at_least(MIN_BITRATE, "--bitrate", MAX_BITRATE),
        help="bit/s (1000000)",
    )
    parser.add_argument(
        "--sdo-timeout",
        type=number_in(0.001, MAX_WAIT_S, "--sdo-timeout"),
        default=0.3,
        metavar="S",
        help="SDO answer timeout (0.3 s)",
    )


def _rig(args: argparse.Namespace) -> RigConfig | None:
    return None if args.rig is None else load_rig(args.rig)


def _bus(args: argparse.Namespace, rig: RigConfig | None, node: NodeConfig | None) -> BusConfig:
    """The bus the options name: the rig file's (by --bus, the node's, or its only one)."""
    base = None
    if rig is not None:
        names = [bus.name for bus in rig.buses]
        wanted = args.bus or (node.bus if node is not None else None)
        if wanted is None and len(names) > 1:
            raise UsageError(f"{args.rig} has buses {', '.join(names)}: choose one with --bus")
        wanted = wanted or names[0]
        if wanted not in names:
            raise UsageError(f"{args.rig} has no bus {wanted!r} (buses: {', '.join(names)})")
        base = next(bus for bus in rig.buses if bus.name == wanted)
    elif args.bus is not None:
        raise UsageError("--bus names a bus of a rig file: give --rig too")
    interface = args.interface or (base.interface if base else None)
    channel = args.channel or (base.channel if base else None)
    if interface is None or channel is None:
        raise UsageError("which bus? give --rig FILE, or --interface and --channel")
    bitrate = args.bitrate or (base.bitrate if base else 1_000_000)
    return BusConfig(base.name if base else channel, interface, channel, bitrate)


def _node(args: argparse.Namespace, rig: RigConfig | None) -> tuple[int, NodeConfig | None]:
    """NODE as an id (and the rig file's node, when it names one)."""
    text = args.node
    if rig is not None:
        for node in rig.nodes:
            if text == node.name or text == str(node.node_id):
                return node.node_id, node
    try:
        node_id = int(text, 0)
    except ValueError:
        known = f" (nodes of the rig file: {', '.join(n.name for n in rig.nodes)})" if rig else ""
        raise UsageError(
            f"NODE must be a node id 1..127 or a node's name, got {text!r}{known}"
        ) from None
    if not 1 <= node_id <= 127:
        raise UsageError(f"a node id is 1..127, got {node_id}")
    return node_id, None


def _eds_of(args: argparse.Namespace, node_id: int, node: NodeConfig | None) -> Eds | None:
    if args.eds is not None:
        return read_eds(str(args.eds), node_id)
    return None if node is None else read_eds(node.eds_path, node_id)


def _ids(text: str) -> list[int]:
    ids: set[int] = set()
    try:
        for part in text.split(","):
            low, _, high = part.partition("-")
            ids.update(range(int(low), int(high or low) + 1))
    except ValueError:
        raise UsageError(
            f"--ids takes ids and ranges such as 1-127 or 1,2,5-8, got {text!r}"
        ) from None
    if not ids or min(ids) < 1 or max(ids) > 127:
        raise UsageError(f"--ids: node ids are 1..127, got {text!r}")
    return sorted(ids)


def _scan(args: argparse.Namespace) -> int:
    ids = _ids(args.ids)
    with BusTool(_bus(args, _rig(args), None), sdo_timeout_s=args.sdo_timeout) as tool:
        found = tool.scan(ids, wait_s=args.wait)
    if not found:
        print(
            f"visurf can scan: error: no node answered on {tool.bus.name} "
            f"({tool.bus.interface} {tool.bus.channel}); check the wiring, the bit rate "
            "and the ids asked (--ids)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    print(
        f"{'id':>3}  {'device type':<11} {'vendor':<10} {'product':<10} {'revision':<10} "
        f"{'serial':<10} NMT state"
    )
    for node in found:
        cells = [node.device_type, *node.identity]
        shown = ["-" if v is None else f"0x{v:08X}" for v in cells]
        state = node.nmt_state or "(no heartbeat, no guarding answer)"
        print(
            f"{node.node_id:>3}  {shown[0]:<11} "
            + " ".join(f"{s:<10}" for s in shown[1:])
            + f" {state}"
        )
    return EXIT_OK


def _sdo(args: argparse.Namespace, write: bool) -> int:
    rig = _rig(args)
    node_id, node = _node(args, rig)
    index, sub = parse_object(args.object)
    var = value_variable(index, sub, _eds_of(args, node_id, node), args.type)
    if write and var is None:
        raise UsageError("sdo set needs the value's type: give --type, --eds, or --rig with a node")
    data = parse_value(args.value, var) if write and var is not None else b""
    with BusTool(_bus(args, rig, node), sdo_timeout_s=args.sdo_timeout) as tool:
        try:
            if write:
                tool.download(node_id, index, sub, data)
            else:
                data = tool.upload(node_id, index, sub)
        except (SdoAbortedError, SdoCommunicationError) as err:
            print(
                f"visurf can sdo: {describe_sdo_error(err, node_id, index, sub)}", file=sys.stderr
            )
            return EXIT_FAILED
    verb = "written" if write else "="
    print(f"node {node_id} 0x{index:04X}:{sub:02X} {verb} {show_value(data, var)}")
    return EXIT_OK


def _sdo_get(args: argparse.Namespace) -> int:
    return _sdo(args, write=False)


def _sdo_set(args: argparse.Namespace) -> int:
    return _sdo(args, write=True)


def _dump(args: argparse.Namespace) -> int:
    bus = _bus(args, _rig(args), None)
    if args.out is not None:  # a log written as the frames come, like candump's
        output_file(args.out, "the dump")
    if args.out is None:
        dump(bus, sys.stdout, count=args.count, duration_s=args.duration)
        return EXIT_OK
    with open(args.out, "w", encoding="ascii") as out:
        written = dump(bus, out, count=args.count, duration_s=args.duration)
    print(f"{written} frames of {bus.name} written to {args.out}", file=sys.stderr)
    return EXIT_OK


def _eds_check(args: argparse.Namespace) -> int:
    lines, usable = eds_report(read_eds(str(args.file), 1), args.mode)
    print("\n".join(lines))
    if not usable:
        print(
            f"visurf can eds check: error: {args.file} does not describe a drive the master "
            f"can run in {args.mode.upper()} (the report above says why)",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def _pdo(args: argparse.Namespace) -> int:
    rig = _rig(args)
    node_id, node = _node(args, rig)
    eds = _eds_of(args, node_id, node)
    with BusTool(_bus(args, rig, node), sdo_timeout_s=args.sdo_timeout) as tool:
        try:
            tool.upload(node_id, 0x1000, 0)  # on the bus at all? (else a timeout per PDO)
        except (SdoAbortedError, SdoCommunicationError) as err:
            print(f"visurf can pdo: {describe_sdo_error(err, node_id, 0x1000, 0)}", file=sys.stderr)
            return EXIT_FAILED
        try:
            pdos = tool.pdos(node_id, eds)
        except SdoCommunicationError as err:
            print(f"visurf can pdo: node {node_id} stopped answering: {err}", file=sys.stderr)
            return EXIT_FAILED
    for pdo in pdos:
        print("\n".join(describe_pdo(pdo)))
    if not pdos:
        print(f"node {node_id} has no PDO")
    return EXIT_OK
