"""The generated stubs of proto/vtim/v1/terrain.proto (terrain_pb2, terrain_pb2_grpc),
written here when the package is built."""
