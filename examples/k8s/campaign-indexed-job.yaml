# A campaign as a Kubernetes Indexed Job: one shard per completion index, all writing
# into one volume. Kubernetes sets JOB_COMPLETION_INDEX but not the count, so pass
# --shard-count equal to spec.completions. Every pod runs with --resume, so a pod that is
# retried (backoffLimitPerIndex) runs only the runs its shard is still missing.
#
# The image is built from the repository's Dockerfile and pushed where the cluster pulls
# from; the campaign files reach the pods as a ConfigMap (one key per file):
#
#   docker build -t registry.example.org/dfsim:0.1.0 . && docker push registry.example.org/dfsim:0.1.0
#   kubectl create configmap dfsim-campaigns --from-file=campaigns/paper.toml
#   kubectl apply -f examples/k8s/campaign-indexed-job.yaml
#   kubectl wait --for=condition=complete job/dfsim-paper --timeout=12h
# Then run `dfsim status /results/paper` and `dfsim merge /results/paper` in a pod with
# the volume mounted.
apiVersion: batch/v1
kind: Job
metadata:
  name: dfsim-paper
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120   # SIGTERM commits the finished runs
      containers:
        - name: dfsim
          image: registry.example.org/dfsim:0.1.0   # built from the Dockerfile (ENTRYPOINT dfsim)
          args: ["run", "/campaigns/paper.toml", "--out", "/results/paper",
                 "--shard-count", "8", "--threads", "4", "--resume"]
          resources:
            requests: { cpu: "4", memory: 1Gi }
            limits: { cpu: "4", memory: 2Gi }
          volumeMounts:
            - { name: campaigns, mountPath: /campaigns, readOnly: true }
            - { name: results, mountPath: /results }
      volumes:
        - name: campaigns
          configMap: { name: dfsim-campaigns }
        - name: results
          persistentVolumeClaim: { claimName: dfsim-results }   # ReadWriteMany
