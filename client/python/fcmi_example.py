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
    for x in range(width // 3, width, width // 3):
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


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", default="127.0.0.1:50051")
    parser.add_argument("--map-id", default="python-example")
    parser.add_argument("--size", type=int, default=120, help="map side in cells")
    parser.add_argument("--scans", type=int, default=20, help="updates to stream")
    args = parser.parse_args()

    stub = fcmi_pb2_grpc.FcmiStub(grpc.insecure_channel(args.server))
    truth = building(args.size, args.size)
    unknown = np.full(truth.shape, -1.0, dtype=np.float32)  # -1 marks unknown cells
    info = stub.CreateMap(fcmi_pb2.CreateMapRequest(
        map_id=args.map_id,
        geometry=fcmi_pb2.GridGeometry(width=args.size, height=args.size, resolution=0.1),
        cells=fcmi_pb2.CellValues(occupancy=fcmi_pb2.FloatValues(values=unknown.ravel())),
        settings=fcmi_pb2.MapSettings(sensor=fcmi_pb2.SensorSettings(beams=120))))
    print(f"created {info.map_id}: {info.geometry.width} x {info.geometry.height}")

    watch = stub.Watch(fcmi_pb2.WatchRequest(viewpoints=fcmi_pb2.GetViewpointsRequest(
        map_id=args.map_id, k=3, any_cell=True, min_separation_m=1.0)))
    first = next(watch)
    print(f"version {first.version}: best viewpoint "
          f"({first.viewpoints.viewpoints[0].x:.2f}, {first.viewpoints.viewpoints[0].y:.2f})")

    # The robot drives along the middle of the building, scanning as it goes.
    path = [(int(5 + i * (args.size - 10) / max(1, args.scans - 1)), args.size // 2)
            for i in range(args.scans)]
    reply = stub.StreamUpdates(scan_update(args.map_id, truth, robot, 15) for robot in path)
    print(f"streamed {reply.updates} scans, map at version {reply.version}")

    events = 1
    for event in watch:
        events += 1
        best = event.viewpoints.viewpoints[0]
        print(f"version {event.version}: best viewpoint ({best.x:.2f}, {best.y:.2f}), "
              f"MI {best.mi:.1f}")
        if event.version >= reply.version:
            break
    watch.cancel()
    print(json.dumps({"map_id": args.map_id, "final_version": event.version,
                      "watch_events": events, "best": [best.x, best.y, best.mi]}))
    return 0 if event.version == reply.version and math.isfinite(best.mi) else 1


if __name__ == "__main__":
    sys.exit(main())
