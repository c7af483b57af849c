#!/usr/bin/env node
// Checks Kubernetes manifests offline, as an API server would before accepting them:
//  - schema: every object against the Kubernetes OpenAPI schema (kubernetes-models, pinned in
//    package-lock.json), plus unknown fields (kubectl's strict field validation), found by
//    walking the models' type declarations;
//  - rules: the cross-field rules the API server and the kubelet apply to what these manifests
//    use (rules.js), one id each.
//
//   node tools/k8s_check/check.js [--docs FILE]... MANIFEST.yaml|DIR...
//   node tools/k8s_check/check.js --self-test FIXTURES [--docs FILE]... MANIFEST.yaml|DIR...
//
// --docs: a page whose `kubectl create secret ... NAME` lines create Secrets the manifests may
// reference. --self-test: the manifests must pass, and every DIR/broken-<rule>.yaml must fail,
// with exactly the problem its first line names (`# expect: <rule>`). Exit 0 when all is as it
// should be, 1 otherwise, 2 on a usage error or a checker not installed.
'use strict';
const fs = require('fs');
const path = require('path');
const {loadModels} = require('./models');
const {checkRules} = require('./rules');

function usage(why) {
  process.stderr.write(`check.js: ${why}\nusage: check.js [--self-test DIR] [--docs FILE]... ` +
                       'MANIFEST.yaml...\n');
  process.exit(2);
}

// Every object of the files, as {file, index, obj}.
function readObjects(models, files) {
  const out = [];
  for (const file of files) {
    const docs = models.YAML.parseAllDocuments(fs.readFileSync(file, 'utf8'));
    docs.forEach((doc, index) => {
      if (doc.errors.length) {
        out.push({file, index, obj: null, error: `YAML: ${doc.errors[0].message}`});
        return;
      }
      const obj = doc.toJS();
      if (obj !== null && obj !== undefined) out.push({file, index, obj});
    });
  }
  return out;
}

// Secret names created by `kubectl create secret <type> NAME` in the pages.
function secretsCreatedIn(pages) {
  const names = new Set();
  for (const page of pages) {
    const re = /kubectl create secret\s+\S+\s+([a-z0-9][-a-z0-9.]*)/g;
    let m;
    while ((m = re.exec(fs.readFileSync(page, 'utf8'))) !== null) names.add(m[1]);
  }
  return names;
}

// Problems of a set of files: [{where, rule, message}].
function check(models, files, docs) {
  const problems = [];
  const objects = readObjects(models, files);
  for (const o of objects) {
    const where = `${o.file} (document ${o.index + 1}` +
                  (o.obj && o.obj.kind ? `, ${o.obj.kind} ${(o.obj.metadata || {}).name}` : '') +
                  ')';
    o.where = where;
    if (o.error) {
      problems.push({where, rule: 'schema', message: o.error});
      continue;
    }
    for (const p of models.validate(o.obj)) problems.push({where, ...p});
  }
  const valid = objects.filter((o) => o.obj);
  for (const p of checkRules(valid, secretsCreatedIn(docs))) problems.push(p);
  return problems;
}

function print(problems) {
  for (const p of problems) process.stdout.write(`${p.where}: [${p.rule}] ${p.message}\n`);
}

function main(argv) {
  let selfTest = null;
  const docs = [], files = [];
  for (let i = 0; i < argv.length; ++i) {
    if (argv[i] === '--self-test') selfTest = argv[++i];
    else if (argv[i] === '--docs') docs.push(argv[++i]);
    else if (argv[i].startsWith('-')) usage(`unknown flag ${argv[i]}`);
    else if (fs.existsSync(argv[i]) && fs.statSync(argv[i]).isDirectory()) {
      for (const f of fs.readdirSync(argv[i]).filter((n) => /\.ya?ml$/.test(n)).sort()) {
        files.push(path.join(argv[i], f));
      }
    } else files.push(argv[i]);
  }
  if (files.length === 0) usage('no manifest given');
  for (const f of [...files, ...docs]) {
    if (!f || !fs.existsSync(f)) usage(`no file '${f}'`);
  }
  const models = loadModels();
  const problems = check(models, files, docs);
  print(problems);
  let failed = problems.length > 0;
  if (!selfTest) {
    if (!failed) process.stdout.write(`check.js: ${files.length} manifests pass\n`);
    return failed ? 1 : 0;
  }
  const fixtures = fs.readdirSync(selfTest).filter((f) => /^broken-.*\.yaml$/.test(f)).sort();
  if (fixtures.length === 0) {
    process.stdout.write(`self-test: no broken-*.yaml fixture in ${selfTest}\n`);
    return 1;
  }
  for (const name of fixtures) {
    const file = path.join(selfTest, name);
    const first = fs.readFileSync(file, 'utf8').split('\n')[0];
    const m = /^# expect: (\S+)(?: (.*))?$/.exec(first);
    if (!m) {
      process.stdout.write(`self-test: ${file}: first line must be '# expect: <rule> [text]'\n`);
      failed = true;
      continue;
    }
    const got = check(models, [file], []);
    const hit = got.filter((p) => p.rule === m[1] && (!m[2] || p.message.includes(m[2])));
    const other = got.filter((p) => p.rule !== m[1]);
    if (hit.length === 0 || other.length > 0) {
      process.stdout.write(`self-test: ${file} should fail [${m[1]}]${m[2] ? ` '${m[2]}'` : ''}` +
                           ` and nothing else; it gave:\n`);
      print(got);
      failed = true;
    } else {
      process.stdout.write(`self-test: ${name}: fails as it should: ${hit[0].message}\n`);
    }
  }
  if (!failed) {
    process.stdout.write(`check.js: ${files.length} manifests pass, ${fixtures.length} broken ` +
                         'fixtures fail as they should\n');
  }
  return failed ? 1 : 0;
}

process.exit(main(process.argv.slice(2)));
