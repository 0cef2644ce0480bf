#!/usr/bin/env python3
# Makes a run directory with today's calbenchd: faults, pause/resume, prompts, SIGTERM, resume.
import json, os, signal, subprocess, sys, time, urllib.request, shutil
BIN = sys.argv[1]
W = '/tmp/legacy/work'
shutil.rmtree(W, ignore_errors=True); os.makedirs(W + '/data')
def wait_file(p, t=20):
    for _ in range(int(t * 20)):
        if os.path.exists(p) and os.path.getsize(p) > 0: return json.load(open(p))
        time.sleep(0.05)
    raise SystemExit('no ' + p)
sim = subprocess.Popen([BIN + '/calbench-sim', '--config', '/tmp/legacy/bench.json', '--time-scale', '0.02',
                        '--faults', '/tmp/legacy/faults.json', '--ready-file', W + '/sim.json'],
                       stderr=open(W + '/sim.log', 'w'))
wait_file(W + '/sim.json')
def start_daemon(n):
    r = W + '/daemon%d.json' % n
    d = subprocess.Popen([BIN + '/calbenchd', '--config', W + '/sim.json', '--data-dir', W + '/data',
                          '--listen', '127.0.0.1:0', '--ready-file', r], stderr=open(W + '/daemon%d.log' % n, 'w'))
    return d, wait_file(r)
d, ready = start_daemon(1)
token = open(ready['token_file']).read().strip()
url = ready['url']
def api(method, path, body=None):
    req = urllib.request.Request(url + path, data=body.encode() if body else (b'' if method == 'POST' else None),
                                 method=method, headers={'Authorization': 'Bearer ' + token})
    try:
        with urllib.request.urlopen(req, timeout=10) as r: return r.status, json.loads(r.read() or b'null')
    except urllib.error.HTTPError as e: return e.code, e.read().decode()
def wait_state(rid, states, t=60):
    for _ in range(int(t * 50)):
        s, st = api('GET', '/api/v1/runs/' + rid)
        if st['state'] in states: return st
        time.sleep(0.02)
    raise SystemExit('state never in %s: %s' % (states, st))
s, r = api('POST', '/api/v1/runs', open('/tmp/legacy/seq.json').read())
assert s == 201, r
rid = r['id']; print('run', rid)
wait_state(rid, ['waiting-for-operator'])
print(api('POST', '/api/v1/runs/%s/pause' % rid))
print(api('POST', '/api/v1/runs/%s/ack' % rid))
wait_state(rid, ['paused'])
time.sleep(0.1)
print(api('POST', '/api/v1/runs/%s/resume' % rid))
st = wait_state(rid, ['waiting-for-operator'])
print('second prompt', st)
d.send_signal(signal.SIGTERM); d.wait(timeout=30)
d, ready = start_daemon(2)
token = open(ready['token_file']).read().strip(); url = ready['url']
print(api('GET', '/api/v1/runs/' + rid)[1]['state'])
print(api('POST', '/api/v1/runs/%s/resume' % rid))
wait_state(rid, ['waiting-for-operator'])
print(api('POST', '/api/v1/runs/%s/ack' % rid))
st = wait_state(rid, ['completed', 'failed', 'aborted'])
print('final', st)
d.send_signal(signal.SIGTERM); d.wait(timeout=30)
sim.send_signal(signal.SIGTERM); sim.wait(timeout=30)
print(W + '/data/runs/' + rid)
