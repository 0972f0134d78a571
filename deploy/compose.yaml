# gentrackd and a detector sharing shared memory. Both run as the same uid, share the host's
# IPC namespace (so /dev/shm is common) and the iceoryx2 root under /tmp/iceoryx2.
services:
  gentrackd:
    build: { context: .., dockerfile: deploy/Containerfile }
    ipc: host
    shm_size: "256m"
    user: "10001"
    volumes:
      - iceoryx2-root:/tmp/iceoryx2
    restart: on-failure
  detector:
    build: { context: .., dockerfile: deploy/Containerfile }
    entrypoint: ["/usr/local/bin/gentrack", "replay", "--sim", "barn", "--sim-frames", "100000", "--camera", "cam0", "--fps", "15"]
    ipc: host
    user: "10001"
    volumes:
      - iceoryx2-root:/tmp/iceoryx2
    depends_on: [gentrackd]
    restart: on-failure
volumes:
  iceoryx2-root: {}
