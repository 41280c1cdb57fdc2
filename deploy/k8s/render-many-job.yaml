# A preview library rendered by 4 pods at once: an Indexed Job gives each pod
# its JOB_COMPLETION_INDEX, and `render-many --shard K/N` renders every N-th
# request from the K-th, so the pods split the manifest without talking to
# each other. Outputs go to one shared volume; a pod that is retried resumes
# (what is already there with the same request is skipped), and a file is
# never seen half-written. Keep `completions`, `parallelism` and the N of
# --shard equal.
apiVersion: batch/v1
kind: Job
metadata:
  name: swatch-render-library
  labels:
    app.kubernetes.io/name: swatch
    app.kubernetes.io/component: render-many
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  ttlSecondsAfterFinished: 86400
  template:
    metadata:
      labels:
        app.kubernetes.io/name: swatch
        app.kubernetes.io/component: render-many
    spec:
      restartPolicy: OnFailure
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: render-many
          image: swatch:0.1.0
          args:
            - render-many
            - /library/manifest.jsonl
            - --out-dir
            - /previews
            - --shard
            - $(JOB_COMPLETION_INDEX)/4
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              memory: 2Gi
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: library
              mountPath: /library
              readOnly: true
            - name: previews
              mountPath: /previews
      volumes:
        - name: library
          configMap:
            name: swatch-library
        - name: previews
          persistentVolumeClaim:
            claimName: swatch-previews
