// The cross-field rules the API server (and, for ports, the kubelet) applies to what the
// manifests of deploy/k8s use, which no schema states. Each has an id, and a broken fixture in
// fixtures/ that must fail with it (check.js --self-test).
//   job-restart-policy    a Job's pods restart Never or OnFailure; backoffLimitPerIndex needs
//                         Never
//   job-indexed           backoffLimitPerIndex, maxFailedIndexes and $JOB_COMPLETION_INDEX need
//                         completionMode Indexed, which needs completions
//   selector-labels       a workload's selector matches its pod template's labels
//   headless-service      a StatefulSet's serviceName is a headless Service (clusterIP None) of
//                         the set that selects its pods
//   probe-port            a probe's port is a port of its container (a name or a number)
//   service-target-port   a Service's named targetPort is a port of the pods it selects
//   volume-ref            a volumeMount names a volume of the pod (or a claim template)
//   object-ref            a referenced ConfigMap or PersistentVolumeClaim is in the set, a
//                         Secret in the set or created by a documented `kubectl create secret`
//   image-tag             an image is pinned: a tag other than latest, or a digest
'use strict';

// The pod template and its owner, for each workload.
function podTemplates(objects) {
  const out = [];
  for (const o of objects) {
    const spec = o.obj.spec || {};
    if (['Job', 'StatefulSet', 'Deployment', 'DaemonSet', 'ReplicaSet'].includes(o.obj.kind) &&
        spec.template) {
      out.push({owner: o, template: spec.template, spec});
    } else if (o.obj.kind === 'Pod') {
      out.push({owner: o, template: {metadata: o.obj.metadata, spec}, spec: {}});
    }
  }
  return out;
}

function matches(selector, labels) {
  if (!selector) return false;
  labels = labels || {};
  for (const [k, v] of Object.entries(selector.matchLabels || {})) {
    if (labels[k] !== v) return false;
  }
  for (const e of selector.matchExpressions || []) {
    const has = Object.prototype.hasOwnProperty.call(labels, e.key);
    if (e.operator === 'In' && !(has && e.values.includes(labels[e.key]))) return false;
    if (e.operator === 'NotIn' && has && e.values.includes(labels[e.key])) return false;
    if (e.operator === 'Exists' && !has) return false;
    if (e.operator === 'DoesNotExist' && has) return false;
  }
  return true;
}

function containersOf(podSpec) {
  return [...(podSpec.initContainers || []), ...(podSpec.containers || [])];
}

function portMatches(port, c) {
  return (c.ports || []).some((p) => (typeof port === 'string' ? p.name === port
                                                                : p.containerPort === port));
}

function checkRules(objects, documentedSecrets) {
  const problems = [];
  const add = (o, rule, message) => problems.push({where: o.where, rule, message});
  const named = (kind) => new Set(objects.filter((o) => o.obj.kind === kind)
                                      .map((o) => (o.obj.metadata || {}).name));
  const secrets = new Set([...named('Secret'), ...documentedSecrets]);
  const configMaps = named('ConfigMap');
  const claims = named('PersistentVolumeClaim');
  const services = objects.filter((o) => o.obj.kind === 'Service');
  const templates = podTemplates(objects);

  for (const {owner, template, spec} of templates) {
    const pod = template.spec || {};
    const labels = (template.metadata || {}).labels || {};
    const kind = owner.obj.kind;
    if (kind === 'Job') {
      const rp = pod.restartPolicy;
      if (rp !== 'Never' && rp !== 'OnFailure') {
        add(owner, 'job-restart-policy',
            `spec.template.spec.restartPolicy: a Job's pods need Never or OnFailure, not ${rp}`);
      }
      if (spec.backoffLimitPerIndex !== undefined && rp !== 'Never') {
        add(owner, 'job-restart-policy',
            'spec.backoffLimitPerIndex: requires spec.template.spec.restartPolicy Never ' +
            `(it is ${rp})`);
      }
      const indexed = spec.completionMode === 'Indexed';
      for (const f of ['backoffLimitPerIndex', 'maxFailedIndexes']) {
        if (spec[f] !== undefined && !indexed) {
          add(owner, 'job-indexed', `spec.${f}: requires spec.completionMode Indexed`);
        }
      }
      if (indexed && spec.completions === undefined) {
        add(owner, 'job-indexed', 'spec.completions: required when completionMode is Indexed');
      }
      if (!indexed && JSON.stringify(pod).includes('JOB_COMPLETION_INDEX')) {
        add(owner, 'job-indexed',
            '$JOB_COMPLETION_INDEX is set only in the pods of an Indexed Job (completionMode)');
      }
    } else if (!matches(spec.selector, labels)) {
      add(owner, 'selector-labels',
          'spec.selector does not match spec.template.metadata.labels (the API server refuses it)');
    }
    if (kind === 'StatefulSet') {
      const svc = services.find((s) => s.obj.metadata.name === spec.serviceName);
      if (!svc) {
        add(owner, 'headless-service', `spec.serviceName: no Service ${spec.serviceName} here`);
      } else if (svc.obj.spec.clusterIP !== 'None') {
        add(owner, 'headless-service',
            `spec.serviceName: Service ${spec.serviceName} is not headless (clusterIP: None): ` +
            "the pods' own DNS names need a headless Service");
      } else if (!matches({matchLabels: svc.obj.spec.selector}, labels)) {
        add(owner, 'headless-service',
            `spec.serviceName: Service ${spec.serviceName} does not select this StatefulSet's pods`);
      }
    }
    const volumes = new Set((pod.volumes || []).map((v) => v.name));
    for (const t of spec.volumeClaimTemplates || []) volumes.add(t.metadata.name);
    for (const c of containersOf(pod)) {
      for (const probe of ['startupProbe', 'readinessProbe', 'livenessProbe']) {
        const p = c[probe];
        if (!p) continue;
        const handler = p.httpGet || p.tcpSocket || p.grpc;
        if (handler && !portMatches(handler.port, c)) {
          add(owner, 'probe-port',
              `container ${c.name}: ${probe} port ${handler.port} is not a port of the container`);
        }
      }
      for (const m of c.volumeMounts || []) {
        if (!volumes.has(m.name)) {
          add(owner, 'volume-ref', `container ${c.name}: volumeMount ${m.name} names no volume`);
        }
      }
      if (!/^[^:@]+(:[^:@/]+|@sha256:[0-9a-f]{64})$/.test(c.image || '') ||
          /:latest$/.test(c.image)) {
        add(owner, 'image-tag',
            `container ${c.name}: image ${c.image} is not pinned (give a version tag or a digest)`);
      }
    }
    for (const v of pod.volumes || []) {
      if (v.secret && !secrets.has(v.secret.secretName)) {
        add(owner, 'object-ref',
            `volume ${v.name}: Secret ${v.secret.secretName} is neither here nor created by a ` +
            'documented `kubectl create secret`');
      }
      if (v.configMap && !configMaps.has(v.configMap.name)) {
        add(owner, 'object-ref', `volume ${v.name}: no ConfigMap ${v.configMap.name} here`);
      }
      if (v.persistentVolumeClaim && !claims.has(v.persistentVolumeClaim.claimName)) {
        add(owner, 'object-ref',
            `volume ${v.name}: no PersistentVolumeClaim ${v.persistentVolumeClaim.claimName} here`);
      }
    }
  }
  for (const svc of services) {
    const selected = templates.filter(
        (t) => svc.obj.spec.selector &&
               matches({matchLabels: svc.obj.spec.selector}, (t.template.metadata || {}).labels));
    for (const p of svc.obj.spec.ports || []) {
      if (typeof p.targetPort !== 'string') continue;
      for (const t of selected) {
        if (!containersOf(t.template.spec || {}).some((c) => portMatches(p.targetPort, c))) {
          add(svc, 'service-target-port',
              `port ${p.name || p.port}: targetPort ${p.targetPort} is not a port of the pods of ` +
              `${t.owner.obj.kind} ${t.owner.obj.metadata.name}`);
        }
      }
    }
  }
  return problems;
}

module.exports = {checkRules};
