# The gRPC server (fcmi-server) adapts core/ to the fcmi.v1 protocol. It is
# built on top of the engine in a later milestone.
