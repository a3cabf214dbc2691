// Checks build/lcmtypes/lane_types.jar: every lcmtypes/*.lcm type has its class in the jar, and
// each class decodes the bytes the C++ side encoded (lane-lcm-samples) and re-encodes them
// byte for byte. Usage: java -cp lcm.jar:lane_types.jar:. JarCheck <jar> <lcmtypes dir> <samples dir>
import java.io.*;
import java.nio.file.*;
import java.util.*;
import java.util.jar.*;

public class JarCheck {
  public static void main(String[] args) throws Exception {
    Set<String> entries = new HashSet<>();
    try (JarFile jar = new JarFile(args[0])) {
      for (Enumeration<JarEntry> e = jar.entries(); e.hasMoreElements();) entries.add(e.nextElement().getName());
    }
    File[] lcm = new File(args[1]).listFiles((d, n) -> n.endsWith(".lcm"));
    int failures = 0, checked = 0;
    for (File f : lcm) {
      String type = f.getName().replace(".lcm", "");
      if (!entries.contains("lane/" + type + ".class")) {
        System.out.println("MISSING lane/" + type + ".class in jar");
        failures++;
        continue;
      }
      byte[] bytes = Files.readAllBytes(Paths.get(args[2], type + ".bin"));
      Class<?> c = Class.forName("lane." + type);
      Object m = c.getConstructor(byte[].class).newInstance((Object) bytes);
      ByteArrayOutputStream bos = new ByteArrayOutputStream();
      c.getMethod("encode", DataOutput.class).invoke(m, new DataOutputStream(bos));
      if (!Arrays.equals(bos.toByteArray(), bytes)) {
        System.out.println("MISMATCH re-encoding lane." + type);
        failures++;
      }
      checked++;
    }
    // Spot-check decoded field values of the richest type.
    lane.transition_t t = new lane.transition_t(Files.readAllBytes(Paths.get(args[2], "transition_t.bin")));
    if (t.actor_id != 3 || t.record_seq != 42 || !t.task.equals("lift") || t.images.length != 96 || !t.is_demo) {
      System.out.println("WRONG FIELDS in transition_t");
      failures++;
    }
    System.out.println("checked " + checked + " types, " + failures + " failures");
    System.exit(failures == 0 && checked == lcm.length ? 0 : 1);
  }
}
