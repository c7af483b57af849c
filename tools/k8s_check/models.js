// The Kubernetes OpenAPI schema, from the npm packages of package.json (kubernetes-models'
// compiled validators and its type declarations), found where deploy/setup.sh installs them:
// $VISA_K8S_CHECK_MODULES, else /usr/local/lib/visa-k8s-check/node_modules, else a
// `npm ci` beside this file. The installed versions must be those of package-lock.json.
'use strict';
const fs = require('fs');
const path = require('path');

const kInstalled = '/usr/local/lib/visa-k8s-check/node_modules';

function fail(why) {
  process.stderr.write(`check.js: ${why}\n`);
  process.exit(2);
}

function modulesDir() {
  const candidates = [process.env.VISA_K8S_CHECK_MODULES, kInstalled,
                      path.join(__dirname, 'node_modules')].filter(Boolean);
  const lock = JSON.parse(fs.readFileSync(path.join(__dirname, 'package-lock.json'), 'utf8'));
  for (const dir of candidates) {
    if (!fs.existsSync(path.join(dir, 'kubernetes-models', 'package.json'))) continue;
    for (const [key, entry] of Object.entries(lock.packages)) {
      if (!key.startsWith('node_modules/')) continue;
      const pj = path.join(dir, key.slice('node_modules/'.length), 'package.json');
      const version = fs.existsSync(pj) ? JSON.parse(fs.readFileSync(pj, 'utf8')).version : null;
      if (version !== entry.version) {
        fail(`${dir}: ${key.slice(13)} is ${version || 'missing'}, package-lock.json pins ` +
             `${entry.version}: run \`sudo bash deploy/setup.sh\` (or \`npm ci\` in ` +
             `${__dirname}) again`);
      }
    }
    return dir;
  }
  fail(`the manifest checker's npm packages are not installed (looked in ` +
       `${candidates.join(', ')}): run \`sudo bash deploy/setup.sh\`, or \`npm ci\` in ${__dirname}`);
}

// One property of a declared interface: its name and the interface it holds ('' for a
// primitive, a map or anything not walked), and whether it is a list of them.
function parseInterface(file) {
  const text = fs.readFileSync(file, 'utf8').replace(/\/\*[\s\S]*?\*\//g, '');
  const imports = {};
  for (const m of text.matchAll(/import \{ (\w+) \} from "([^"]+)";/g)) imports[m[1]] = m[2];
  const start = text.indexOf('export interface ');
  if (start < 0) return null;
  const props = {};
  let depth = 0;
  for (const line of text.slice(text.indexOf('{', start) + 1).split('\n')) {
    if (depth === 0) {
      if (/^\s*\}/.test(line)) break;
      const m = /^\s*"([^"]+)"\??: (.*?);?$/.exec(line);
      if (m) {
        const t = /^(Array<)?(I\w+)>?$/.exec(m[2]);
        props[m[1]] = t && imports[t[2]] ? {from: imports[t[2]], list: !!t[1]} : {from: ''};
      }
    }
    depth += (line.match(/\{/g) || []).length - (line.match(/\}/g) || []).length;
  }
  return props;
}

function loadModels() {
  const dir = modulesDir();
  const YAML = require(path.join(dir, 'yaml'));
  const cache = new Map();
  // The declaration file of an import seen from `fromFile` (relative or a package path).
  const resolve = (spec, fromFile) =>
    (spec.startsWith('.') ? path.resolve(path.dirname(fromFile), spec) : path.join(dir, spec)) +
    '.d.ts';
  const declared = (file) => {
    if (!cache.has(file)) cache.set(file, fs.existsSync(file) ? parseInterface(file) : null);
    return cache.get(file);
  };
  // Fields of `value` that its declared type does not have (strict field validation).
  const unknownFields = (value, file, at, out) => {
    const props = declared(file);
    if (!props || value === null || typeof value !== 'object' || Array.isArray(value)) return;
    for (const [key, v] of Object.entries(value)) {
      const p = props[key];
      if (!p) {
        out.push(`${at}/${key}: unknown field "${key}"`);
        continue;
      }
      if (!p.from) continue;
      const sub = resolve(p.from, file);
      if (p.list && Array.isArray(v)) v.forEach((e, i) => unknownFields(e, sub, `${at}/${key}/${i}`, out));
      else if (!p.list) unknownFields(v, sub, `${at}/${key}`, out);
    }
  };
  const validate = (obj) => {
    if (!obj || typeof obj !== 'object' || !obj.apiVersion || !obj.kind) {
      return [{rule: 'schema', message: 'not a Kubernetes object (apiVersion and kind needed)'}];
    }
    const modelPath = path.join(dir, 'kubernetes-models', obj.apiVersion, obj.kind);
    if (!fs.existsSync(`${modelPath}.js`)) {
      return [{rule: 'schema', message: `unknown kind ${obj.kind} in ${obj.apiVersion}`}];
    }
    const Model = require(modelPath)[obj.kind];
    const problems = [];
    try {
      new Model(obj).validate();
    } catch (e) {
      problems.push({rule: 'schema', message: e.message});
    }
    const unknown = [];
    unknownFields(obj, `${modelPath}.d.ts`, '', unknown);
    for (const u of unknown) problems.push({rule: 'schema', message: u});
    return problems;
  };
  return {YAML, validate};
}

module.exports = {loadModels};
