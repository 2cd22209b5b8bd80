"""A publisher (this process) at ~4 kHz to a subscriber process killed after 0.3-0.6 s; the publish() calls longer
than 50 ms in the 5 s after each kill (docs/reliability.md, "A killed recorder noticed after 3.01 s").

    gcc -shared -fPIC -O2 -o bench/probes/dead_shm_reader/diehold.so bench/probes/dead_shm_reader/diehold.c -ldl
    ./scripts/bench bench/probes/dead_shm_reader/publish_to_a_dead_reader.py N hold|kill [VAR=VALUE ...]

``kill``: SIGKILL at a random moment; ``hold``: the subscriber kills itself right after taking a process-shared
mutex (diehold.so, LD_PRELOAD). VAR=VALUE: the subscriber's environment (FASTDDS_BUILTIN_TRANSPORTS=UDPv4)."""
import os, random, signal, subprocess, sys, threading, time
import rclpy
from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import Runtime
from shake_table_msgs.msg import TableState
SUB = '''
import rclpy, time
from shake_table_graph.qos import step_qos
from shake_table_graph.runtime import Runtime
from shake_table_msgs.msg import TableState
with Runtime(handle_signals=False) as rt:
    n = rclpy.create_node('victim', context=rt.context)
    n.create_subscription(TableState, '/exp/state', lambda m: None, step_qos())
    ex = rclpy.executors.SingleThreadedExecutor(context=rt.context); ex.add_node(n)
    print('ready', flush=True)
    while True: ex.spin_once(timeout_sec=0.1)
'''
N = int(sys.argv[1]); HOLD = sys.argv[2] == 'hold'; extra = dict(a.split('=', 1) for a in sys.argv[3:])
with Runtime(handle_signals=False) as rt:
    node = rclpy.create_node('exp_pub', context=rt.context)
    pub = node.create_publisher(TableState, '/exp/state', step_qos())
    worst = []
    for i in range(N):
        trigger = f'/tmp/diehold_trigger_{os.getpid()}_{i}'
        if os.path.exists(trigger): os.remove(trigger)
        env = {**os.environ, **extra, 'DIEHOLD_TRIGGER': trigger}
        if HOLD: env['LD_PRELOAD'] = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'diehold.so')
        sub = subprocess.Popen([sys.executable, '-c', SUB], env=env, stdout=subprocess.PIPE, text=True)
        sub.stdout.readline()
        t_end = time.monotonic() + 30
        while pub.get_subscription_count() == 0 and time.monotonic() < t_end:
            time.sleep(0.01)
        msg = TableState(); k = 0
        kill_at = time.monotonic() + random.uniform(0.3, 0.6); killed = None; longest = 0.0; longs = []
        while True:
            now = time.monotonic()
            if killed is None and now >= kill_at:
                if HOLD: open(trigger, 'w').close()
                else: sub.send_signal(signal.SIGKILL)
                killed = now
            if killed is not None and now - killed > 5.0:
                break
            msg.step = k; k += 1
            t0 = time.monotonic(); pub.publish(msg); d = time.monotonic() - t0
            if killed is not None:
                longest = max(longest, d)
                if d > 0.05: longs.append((round(t0 - killed, 3), round(d, 3)))
            time.sleep(0.00025)
        sub.wait()
        worst.append(longest)
        died = time.monotonic()
        print(f'{i}: victim exit {sub.returncode}; longest publish after the kill {longest*1e3:.1f} ms; publishes > 50 ms (s after the trigger, s long): {longs}', flush=True)
    print('runs with a publish > 100 ms:', sum(w > 0.1 for w in worst), 'of', N, '; max %.0f ms' % (max(worst) * 1e3))
