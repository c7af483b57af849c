#!/usr/bin/env bash
# Builds the visa image for real and runs it, with Debian's packages only (no image registry):
#  1. the base: a Debian 12 minbase root filesystem made by mmdebstrap from the apt mirror,
#     imported with podman as localhost/visa-base:bookworm (kept; --rebuild-base remakes it);
#  2. the image: deploy/docker/Dockerfile (build stage: `setup.sh build`; final stage:
#     `setup.sh runtime`), the host's compiler cache mounted into the build;
#  3. its filesystem: every binary present, every library it links found inside the image;
#  4. `visa demo` in a container, then `visa serve` of the demo's bank in a container with its
#     port published, and the gRPC health check from outside it (buf curl, by reflection).
# Prints the image's size. Run as root, by hand (CI does not: a cold run compiles everything):
#   sudo bash deploy/docker/test-image.sh [--rebuild-base] [--tag visa:0.1.0]
#   sudo bash deploy/docker/test-image.sh --prebuilt build/bin   # the final stage alone, over
#                                        # binaries built on this Debian 12 host (a quick run)
# It installs what it needs from Debian (mmdebstrap, podman, buildah) when missing.
set -euo pipefail
here=$(cd "$(dirname "$0")/../.." && pwd)
tag=localhost/visa:0.1.0 base=localhost/visa-base:bookworm rebuild_base=0 prebuilt=""
mirror=${VISA_APT_MIRROR:-http://deb.debian.org/debian}
while [ $# -gt 0 ]; do
  case "$1" in
    --rebuild-base) rebuild_base=1; shift ;;
    --tag) tag=$2; shift 2 ;;
    --prebuilt) prebuilt=$(cd "$2" && pwd); shift 2 ;;
    -h|--help) sed -n '2,15p' "$0"; exit 0 ;;
    *) echo "test-image.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ "$(id -u)" -eq 0 ] || { echo "test-image.sh: run as root (podman, mmdebstrap)" >&2; exit 2; }
step() { echo "== test-image: $*"; }
work=$(mktemp -d /tmp/visa-test-image.XXXXXX)
server=""
cleanup() {
  if [ -n "$server" ]; then podman rm -f "$server" > /dev/null 2>&1 || true; fi
  rm -rf "$work"
}
trap cleanup EXIT

need=()
for tool in mmdebstrap podman buildah; do command -v "$tool" > /dev/null || need+=("$tool"); done
if [ "${#need[@]}" -gt 0 ]; then
  step "installing ${need[*]} from Debian"
  apt-get update -q
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${need[@]}" \
    uidmap fuse-overlayfs slirp4netns runc
fi

if [ "$rebuild_base" = 1 ] || ! podman image exists "$base"; then
  step "base: mmdebstrap bookworm minbase from $mirror"
  # No documentation, manual pages or translations, here or in what the image installs later
  # (the options stay in the image's dpkg configuration), copyright files kept; no apt lists
  # (each stage that installs runs apt-get update).
  mmdebstrap --variant=minbase --include=ca-certificates --format=tar \
    --dpkgopt='path-exclude=/usr/share/doc/*' --dpkgopt='path-include=/usr/share/doc/*/copyright' \
    --dpkgopt='path-exclude=/usr/share/man/*' --dpkgopt='path-exclude=/usr/share/info/*' \
    --dpkgopt='path-exclude=/usr/share/locale/*' \
    --customize-hook='rm -rf "$1"/var/lib/apt/lists/* "$1"/var/cache/apt/*.bin' bookworm \
    "$work/rootfs.tar" "deb $mirror bookworm main" "deb $mirror bookworm-updates main" \
    "deb ${mirror%/debian}/debian-security bookworm-security main"
  podman import --change 'CMD ["/bin/bash"]' "$work/rootfs.tar" "$base" > /dev/null
  rm -f "$work/rootfs.tar"
fi

# Containers here: podman's default ulimits raise the open-files limit, which needs
# CAP_SYS_RESOURCE (a sandbox may lack it): ask for the limits this shell has. crun refuses
# some hosts' cgroup layout (v1 beside v2, "hybrid"): then runc.
ul=(--ulimit "nofile=$(ulimit -Hn):$(ulimit -Hn)" --ulimit nproc=4096:4096)
rt=()
if ! podman run --rm "${ul[@]}" "$base" /bin/true 2> "$work/crun.err"; then
  echo "test-image: crun cannot start a container here ($(tail -1 "$work/crun.err")); using runc"
  command -v runc > /dev/null || DEBIAN_FRONTEND=noninteractive apt-get install -y -q runc
  rt=(--runtime "$(command -v runc)")
  podman run --rm "${rt[@]}" "${ul[@]}" "$base" /bin/true
fi

step "image: podman build $tag${prebuilt:+ (final stage over $prebuilt)}"
started=$(date +%s)
binaries=(visa visa_vlm_sim visa_gen_dataset visa_noisy_detections visa_train_demo visa-publish-bank)
if [ -n "$prebuilt" ]; then
  # The Dockerfile's final stage alone, the binaries from a context of their own.
  ctx=$work/context
  mkdir -p "$ctx/bin" "$ctx/deploy"
  for bin in visa visa_vlm_sim visa_gen_dataset visa_noisy_detections visa_train_demo; do
    [ -x "$prebuilt/$bin" ] || { echo "test-image: no $prebuilt/$bin (build it)" >&2; exit 2; }
    strip -o "$ctx/bin/$bin" "$prebuilt/$bin"
  done
  cp "$here/deploy/publish-bank.sh" "$ctx/bin/visa-publish-bank"
  cp "$here/deploy/setup.sh" "$ctx/deploy/setup.sh"
  { echo 'ARG BASE'; sed -n '/^FROM ${BASE}$/,$p' "$here/deploy/docker/Dockerfile" \
      | sed 's|^COPY --from=build /opt/visa/bin/ |COPY bin/ |'; } > "$ctx/Dockerfile"
  podman build "${rt[@]}" "${ul[@]}" -f "$ctx/Dockerfile" --build-arg "BASE=$base" -t "$tag" \
    "$ctx"
else
  cache=()
  if command -v ccache > /dev/null; then
    cache=(-v "$(ccache -k cache_dir):/ccache")
  fi
  revision=$(git -C "$here" rev-parse --short=12 HEAD 2>/dev/null || echo unknown)
  podman build "${rt[@]}" "${ul[@]}" -f "$here/deploy/docker/Dockerfile" --build-arg "BASE=$base" \
    --build-arg "VISA_GIT_REVISION=$revision" "${cache[@]}" -t "$tag" "$here"
fi
echo "built in $(( $(date +%s) - started )) s"
size=$(podman image inspect --format '{{.Size}}' "$tag")
echo "image size: $size bytes ($(( size / 1000000 )) MB); base: $(podman image inspect \
  --format '{{.Size}}' "$base") bytes"

step "filesystem: the binaries and the libraries they link"
mnt=$(podman image mount "$tag")
for bin in "${binaries[@]}"; do
  [ -x "$mnt/usr/local/bin/$bin" ] || { echo "missing /usr/local/bin/$bin" >&2; exit 1; }
done
for bin in visa visa_vlm_sim visa_gen_dataset; do
  if chroot "$mnt" /usr/bin/ldd "/usr/local/bin/$bin" | grep 'not found'; then
    echo "$bin: a library it links is not in the image" >&2
    exit 1
  fi
done
# The image codecs, opened at run time (imaging/image_codec.h): present too.
ls "$mnt"/usr/lib/x86_64-linux-gnu/libopencv_imgcodecs.so.* > /dev/null
chroot "$mnt" /usr/local/bin/visa version
podman image unmount "$tag" > /dev/null

step "visa demo in a container"
mkdir -p "$work/out" && chown 10001:10001 "$work/out"
podman run --rm "${rt[@]}" "${ul[@]}" -v "$work/out:/out" "$tag" demo --out /out/demo --scenes 2
bank=$(find "$work/out/demo" -name 'shard-*-of-*.sqlite' -printf '%h\n' | sort -u | head -1)
[ -n "$bank" ] || { echo "the demo left no bank" >&2; exit 1; }

step "visa serve in a container, health checked from outside"
echo "test-image-reader-token" > "$work/out/reader.tokens"
chown 10001:10001 "$work/out/reader.tokens"
port=$(( 20000 + RANDOM % 20000 ))
server=$(podman run -d "${rt[@]}" "${ul[@]}" -p "127.0.0.1:$port:50051" -v "$work/out:/out" \
  "$tag" serve \
  --server-listen 0.0.0.0:50051 --bank "/out/${bank#"$work/out/"}" --bank-read-only \
  --auth-reader-tokens-file /out/reader.tokens)
health=""
for _ in $(seq 1 60); do
  health=$(buf curl --protocol grpc --http2-prior-knowledge --timeout 2s \
    "http://127.0.0.1:$port/grpc.health.v1.Health/Check" 2>/dev/null || true)
  case "$health" in *SERVING*) break ;; esac
  sleep 1
done
echo "health from outside: $health"
case "$health" in
  *'"status": "SERVING"'*) ;;
  *) podman logs "$server" >&2; echo "test-image: no SERVING answer" >&2; exit 1 ;;
esac
echo "test-image: OK ($tag, $size bytes)"
