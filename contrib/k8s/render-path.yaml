# radcast on Kubernetes: solve a scene once, then render a camera path's frames with an
# Indexed Job whose pods each render one contiguous share, from the solution on a shared
# volume. The same plan as contrib/slurm/render-path.sbatch.
#
#   kubectl apply -f contrib/k8s/render-path.yaml
#   kubectl wait --for=condition=complete job/radcast-render --timeout=24h
#
# Before applying: build an image holding `radcast` on its PATH and the scene files under
# /scenes (for example FROM debian:bookworm-slim, COPY target/release/radcast /usr/local/bin/
# and COPY scenes /scenes), and set `image:` below. Kubernetes has no "after the solve
# succeeded" between Jobs, so each render pod waits in an init container for the solution
# file; `solve --save` writes it by renaming a finished temporary file, so once it exists it
# is whole (delete an old /data/solution.sol before a new run). Edit FRAMES, the task count
# (completions = parallelism = TASKS) and RENDER_ARGS to taste.
# The frames land on the volume under /data/frames; copy them out with `kubectl cp` from any
# pod mounting it, or mount the claim elsewhere.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: radcast-data
spec:
  # ReadWriteMany so the render pods may run on several nodes; a single-node cluster can use
  # ReadWriteOnce.
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 10Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: radcast-solve
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: solve
          image: radcast:latest
          command: [sh, -c]
          args:
            - radcast --quiet solve "$SCENE" --quality "$QUALITY" --save /data/solution.sol
          env:
            - { name: SCENE, value: /scenes/cornell-glass.toml }
            - { name: QUALITY, value: default }
          resources:
            requests: { cpu: "2" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: radcast-data }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: radcast-render
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # A pod that fails is retried with --resume: it redoes only its unfinished frames.
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      initContainers:
        - name: wait-for-solution
          image: radcast:latest
          command: [sh, -c, 'until [ -f /data/solution.sol ]; do sleep 5; done']
          volumeMounts:
            - { name: data, mountPath: /data }
      containers:
        - name: render
          image: radcast:latest
          command: [sh, -c]
          # JOB_COMPLETION_INDEX (0 .. completions-1) picks this pod's share of FRAMES.
          args:
            - |
              set -eu
              first=${FRAMES%%..*}; end=${FRAMES##*..}
              share=$(( (end - first + TASKS - 1) / TASKS ))
              a=$(( first + JOB_COMPLETION_INDEX * share ))
              b=$(( a + share < end ? a + share : end ))
              echo "task $JOB_COMPLETION_INDEX of $TASKS: frames $a..$b of $FRAMES"
              [ "$a" -lt "$b" ] || exit 0
              exec radcast --quiet render "$SCENE" --solution /data/solution.sol \
                --camera-path "$CAMERA_PATH" --fps "$FPS" --frames "$a..$b" --resume \
                -o '/data/frames/frame-{:05}.png' $RENDER_ARGS
          env:
            - { name: SCENE, value: /scenes/cornell-glass.toml }
            - { name: CAMERA_PATH, value: /scenes/paths/cornell-walk.txt }
            - { name: FPS, value: "30" }
            - { name: FRAMES, value: "0..300" }
            # Must equal completions above.
            - { name: TASKS, value: "4" }
            - { name: RENDER_ARGS, value: "--width 1280 --height 720" }
          resources:
            requests: { cpu: "2" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: radcast-data }
