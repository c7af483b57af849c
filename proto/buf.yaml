# buf (npm package @bufbuild/buf, pinned in deploy/setup.sh) over the visa.v1 API. CI
# (deploy/run-tests.sh) runs, from the repository root:
#   buf lint proto                                        # the STANDARD rules
#   buf breaking proto --against proto/visa_v1_image.binpb  # wire and JSON compatibility
# The image is the API as released. After a deliberate change (an addition passes `buf breaking`
# and needs no update; a break needs a new package, visa.v2, or an agreed exception), update it:
#   buf build proto --exclude-source-info -o proto/visa_v1_image.binpb
# grpc/health/v1/health.proto is gRPC's own file, copied as it is: not linted.
version: v2
lint:
  use:
    - STANDARD
  ignore:
    - grpc
breaking:
  use:
    - WIRE_JSON
