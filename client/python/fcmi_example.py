#!/usr/bin/env python3
"""A planner's view of fcmi from Python.

Creates a map from a NumPy array, streams the scans of a robot driving through it as map
updates, and follows the best viewpoints on a watch stream while the surface catches up.

Run it against a server (`cmake --build build` generates the gRPC client modules fcmi_pb2 and
fcmi_pb2_grpc into build/python):

    build/bin/fcmi-server --in-memory &
    PYTHONPATH=build/python python3 client/python/fcmi_example.py --server 127.0.0.1:50051
"""

import argparse
import json
import math
import sys

import grpc
import numpy as np

from fcmi.v1 import fcmi_pb2, fcmi_pb2_grpc


def building(width, height):
    """A floor plan: free rooms, walls with doors, everything unknown until scanned."""
    truth = np.zeros((height, width), dtype=np.float32)
    truth[[0, -1], :] = 1.0
    truth[:, [0, -1]] = 1.0
    # Inner walls only: for a width of 1 (mod 3) the last multiple of width // 3 is the outer
    # wall, whose door would open the building to the outside.
    for x in range(width // 3, width - 1, width // 3):
        truth[:, x] = 1.0
        truth[height // 2 - 3:height // 2 + 3, x] = 0.0  # a door
    return truth


def scan_update(map_id, truth, robot, radius):
    """What a lidar at `robot` sees of `truth`, as a patch of absolute values."""
    x0, y0 = max(0, robot[0] - radius), max(0, robot[1] - radius)
    x1 = min(truth.shape[1], robot[0] + radius + 1)
    y1 = min(truth.shape[0], robot[1] + radius + 1)
    patch = truth[y0:y1, x0:x1]
    return fcmi_pb2.UpdateMapRequest(
        map_id=map_id,
        patches=[fcmi_pb2.Patch(x=x0, y=y0, width=patch.shape[1], height=patch.shape[0],
                                cells=fcmi_pb2.CellValues(
                                    occupancy=fcmi_pb2.FloatValues(values=patch.ravel())))])


# Seconds each unary call may take; the watch has no deadline, as it follows the map.
CALL_TIMEOUT = 60


def connect(args):
    """A stub on a plaintext or TLS channel, and the call metadata carrying the token."""
    options = [("grpc.max_receive_message_length", 64 << 20)]  # the server's default limit
    if args.tls_ca:
        with open(args.tls_ca, "rb") as ca:
            credentials = grpc.ssl_channel_credentials(root_certificates=ca.read())
        channel = grpc.secure_channel(args.server, credentials, options)
    else:
        channel = grpc.insecure_channel(args.server, options)
    metadata = [("authorization", f"Bearer {args.token}")] if args.token else []
    return fcmi_pb2_grpc.FcmiStub(channel), metadata


def best_of(reply):
    """The best viewpoint of a reply, or None when nothing is left to explore."""
    return reply.viewpoints[0] if reply.viewpoints else None


def describe(viewpoint):
    if viewpoint is None:
        return "none (nothing left to explore)"
    return f"({viewpoint.x:.2f}, {viewpoint.y:.2f}), MI {viewpoint.mi:.1f}"


def explore(stub, metadata, args, made):
    """Creates the map (noting it in `made`), scans it and follows the viewpoints."""
    truth = building(args.size, args.size)
    unknown = np.full(truth.shape, -1.0, dtype=np.float32)  # -1 marks unknown cells
    info = stub.CreateMap(fcmi_pb2.CreateMapRequest(
        map_id=args.map_id,
        geometry=fcmi_pb2.GridGeometry(width=args.size, height=args.size, resolution=0.1),
        cells=fcmi_pb2.CellValues(occupancy=fcmi_pb2.FloatValues(values=unknown.ravel())),
        settings=fcmi_pb2.MapSettings(sensor=fcmi_pb2.SensorSettings(beams=120))),
        timeout=CALL_TIMEOUT, metadata=metadata)
    made.append(info.map_id)
    print(f"created {info.map_id}: {info.geometry.width} x {info.geometry.height}")

    watch = stub.Watch(fcmi_pb2.WatchRequest(viewpoints=fcmi_pb2.GetViewpointsRequest(
        map_id=args.map_id, k=3, any_cell=True, min_separation_m=1.0)), metadata=metadata)
    try:
        # A stream that ends without an event raises StopIteration, not an RpcError.
        first = next(watch, None)
        if first is None:
            print(f"fcmi_example: error: the watch of {args.map_id} ended before its first event",
                  file=sys.stderr)
            return False
        print(f"version {first.version}: best viewpoint {describe(best_of(first.viewpoints))}")

        # The robot drives along the middle of the building, scanning as it goes.
        path = [(int(5 + i * (args.size - 10) / max(1, args.scans - 1)), args.size // 2)
                for i in range(args.scans)]
        reply = stub.StreamUpdates((scan_update(args.map_id, truth, robot, 15) for robot in path),
                                   timeout=CALL_TIMEOUT, metadata=metadata)
        print(f"streamed {reply.updates} scans, map at version {reply.version}")

        events, last = 1, first
        for event in watch:
            events, last = events + 1, event
            print(f"version {event.version}: best viewpoint {describe(best_of(event.viewpoints))}")
            if event.version >= reply.version:
                break
    finally:
        watch.cancel()
    best = best_of(last.viewpoints)
    print(json.dumps({"map_id": args.map_id, "final_version": last.version,
                      "watch_events": events,
                      "best": [best.x, best.y, best.mi] if best is not None else None}))
    return last.version == reply.version and (best is None or math.isfinite(best.mi))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default="127.0.0.1:50051")
    parser.add_argument("--map-id", default="python-example")
    parser.add_argument("--size", type=int, default=120, help="map side in cells (at least 20)")
    parser.add_argument("--scans", type=int, default=20, help="updates to stream (at least 1)")
    parser.add_argument("--token", default="", help="bearer token, for a server with --tokens")
    parser.add_argument("--tls-ca", default="", help="PEM CA of a TLS server")
    parser.add_argument("--keep", action="store_true", help="keep the map on the server")
    args = parser.parse_args()
    if args.size < 20 or args.scans < 1:
        parser.error("--size must be at least 20 and --scans at least 1")

    stub, metadata = connect(args)
    made = []
    try:
        ok = explore(stub, metadata, args, made)
    except grpc.RpcError as e:
        hint = (f" (pick another --map-id, or delete it with: fcmi delete {args.map_id})"
                if e.code() == grpc.StatusCode.ALREADY_EXISTS else "")
        print(f"fcmi_example: error: {e.code().name}: {e.details()}{hint}", file=sys.stderr)
        ok = False
    finally:
        if made and not args.keep:
            try:
                stub.DeleteMap(fcmi_pb2.DeleteMapRequest(map_id=made[0]),
                               timeout=CALL_TIMEOUT, metadata=metadata)
            except grpc.RpcError as e:
                print(f"fcmi_example: note: map {made[0]} was not deleted: {e.details()}",
                      file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
