/*
 * CtfDump - the project's LCM messages decoded by the lcm-gen Java classes (docs/tools.md §1),
 * one JSON object a line: {"channel": C, "type": T, "utime": us, "fields": {name: value}}.
 *
 *   java -cp lcm.jar:ctf_types.jar ctftools.CtfDump log FILE TYPE...
 *       every event of the LCM log FILE (read with lcm.jar's log reader, lcm.logging.Log)
 *   java -cp lcm.jar:ctf_types.jar ctftools.CtfDump live URL REGEX COUNT SECONDS TYPE...
 *       the first COUNT messages on the bus URL of the channels matching the regular
 *       expression REGEX (LCM's subscribe), at most SECONDS seconds (exit 3 if fewer)
 *
 * TYPE: the simple names of the generated classes of package ctf (state_t, command_t, ...). An
 * event's type is found by its 8-byte fingerprint (LCM_FINGERPRINT of each class); an event of
 * no given type is printed with "type": null and no fields. Doubles are printed with
 * Double.toString (which parses back to the same double), NaN and infinities as the strings
 * "NaN", "Infinity", "-Infinity" (JSON has no such numbers). The fields are every public
 * instance field of the class, in declaration order.
 *
 * It is what tests/py/test_spy.py uses to prove that the classes lcm-spy is given decode what
 * the nodes send, without a display.
 */
package ctftools;

import java.io.IOException;
import java.lang.reflect.Array;
import java.lang.reflect.Constructor;
import java.lang.reflect.Field;
import java.lang.reflect.Modifier;
import java.nio.ByteBuffer;
import java.util.ArrayList;
import java.util.List;

import lcm.lcm.LCM;
import lcm.lcm.LCMDataInputStream;
import lcm.lcm.LCMSubscriber;
import lcm.logging.Log;

public final class CtfDump {
    private static final class Type {
        final String name;
        final long fingerprint;
        final Constructor<?> fromBytes;
        final List<Field> fields = new ArrayList<>();

        Type(String simpleName) throws ReflectiveOperationException {
            Class<?> c = Class.forName("ctf." + simpleName);
            name = simpleName;
            fingerprint = c.getField("LCM_FINGERPRINT").getLong(null);
            fromBytes = c.getConstructor(byte[].class);
            for (Field f : c.getFields()) {
                if (!Modifier.isStatic(f.getModifiers())) {
                    fields.add(f);
                }
            }
        }
    }

    private final List<Type> types = new ArrayList<>();

    private CtfDump(String[] names, int from) throws ReflectiveOperationException {
        for (int i = from; i < names.length; ++i) {
            types.add(new Type(names[i]));
        }
    }

    private static String quote(String s) {
        StringBuilder b = new StringBuilder("\"");
        for (char ch : s.toCharArray()) {
            if (ch == '"' || ch == '\\') {
                b.append('\\');
            }
            b.append(ch);
        }
        return b.append('"').toString();
    }

    private static String number(Object v) {
        if (v instanceof Double || v instanceof Float) {
            double d = ((Number) v).doubleValue();
            if (Double.isNaN(d) || Double.isInfinite(d)) {
                return quote(Double.toString(d));
            }
            return Double.toString(d);
        }
        return v.toString(); /* byte, short, int, long */
    }

    private static String value(Object v) {
        if (v != null && v.getClass().isArray()) {
            StringBuilder b = new StringBuilder("[");
            int n = Array.getLength(v);
            for (int i = 0; i < n; ++i) {
                b.append(i > 0 ? ", " : "").append(value(Array.get(v, i)));
            }
            return b.append(']').toString();
        }
        return number(v);
    }

    private String line(String channel, long utime, byte[] data) throws ReflectiveOperationException {
        long fp = data.length >= 8 ? ByteBuffer.wrap(data, 0, 8).getLong() : 0L;
        StringBuilder b = new StringBuilder();
        b.append("{\"channel\": ").append(quote(channel)).append(", \"utime\": ").append(utime);
        for (Type t : types) {
            if (t.fingerprint == fp) {
                Object msg = t.fromBytes.newInstance((Object) data);
                b.append(", \"type\": ").append(quote(t.name)).append(", \"fields\": {");
                boolean first = true;
                for (Field f : t.fields) {
                    b.append(first ? "" : ", ").append(quote(f.getName())).append(": ");
                    b.append(value(f.get(msg)));
                    first = false;
                }
                return b.append("}}").toString();
            }
        }
        return b.append(", \"type\": null}").toString();
    }

    private int dumpLog(String path) throws IOException, ReflectiveOperationException {
        Log log = new Log(path, "r");
        try {
            while (true) {
                Log.Event ev;
                try {
                    ev = log.readNext();
                } catch (java.io.EOFException e) {
                    break;
                }
                System.out.println(line(ev.channel, ev.utime, ev.data));
            }
        } finally {
            log.close();
        }
        System.out.flush();
        return 0;
    }

    private int dumpLive(String url, String regex, int count, double seconds)
            throws IOException, InterruptedException {
        final List<String> out = new ArrayList<>();
        final Object lock = new Object();
        LCM lc = new LCM(url);
        lc.subscribe(regex, new LCMSubscriber() {
            @Override
            public void messageReceived(LCM l, String channel, LCMDataInputStream ins) {
                try {
                    byte[] data = new byte[ins.available()];
                    ins.readFully(data);
                    String s = line(channel, System.currentTimeMillis() * 1000L, data);
                    synchronized (lock) {
                        if (out.size() < count) {
                            out.add(s);
                        }
                        lock.notifyAll();
                    }
                } catch (IOException | ReflectiveOperationException e) {
                    System.err.println("CtfDump: " + channel + ": " + e);
                }
            }
        });
        long end = System.nanoTime() + (long) (seconds * 1e9);
        synchronized (lock) {
            while (out.size() < count && System.nanoTime() < end) {
                lock.wait(Math.max(1L, (end - System.nanoTime()) / 1000000L));
            }
            for (String s : out) {
                System.out.println(s);
            }
        }
        System.out.flush();
        lc.close();
        if (out.size() < count) {
            System.err.println("CtfDump: " + out.size() + " of " + count + " messages in " + seconds + " s");
            return 3;
        }
        return 0;
    }

    public static void main(String[] args) throws Exception {
        int rc;
        if (args.length >= 3 && args[0].equals("log")) {
            rc = new CtfDump(args, 2).dumpLog(args[1]);
        } else if (args.length >= 6 && args[0].equals("live")) {
            rc = new CtfDump(args, 5).dumpLive(args[1], args[2], Integer.parseInt(args[3]),
                    Double.parseDouble(args[4]));
        } else {
            System.err.println("usage: CtfDump log FILE TYPE... | CtfDump live URL REGEX COUNT SECONDS TYPE...");
            rc = 2;
        }
        System.exit(rc);
    }
}
