# Simulated hosts for the whole-system tests (sourced by tests/system/lan.sh and scripts/smoke):
# network namespaces joined to this one by veth pairs on a bridge that carries multicast, so LCM
# with ttl=1 reaches every host and nothing leaves the test's private namespace.

declare -A host_pid  # host name -> pid of the process holding its namespace
HOST_PIDS=()

# This namespace becomes host A: bridge br0 at 10.77.0.1/24, multicast routed over it.
make_bridge() {
  ip link add br0 type bridge
  ip link set br0 type bridge mcast_snooping 0
  ip addr add 10.77.0.1/24 dev br0
  ip link set br0 up
  ip route replace 224.0.0.0/4 dev br0
}

# add_host NAME N: a new namespace with eth0 = 10.77.0.N on the bridge (link veth-NAME here).
# Run a command there with: nsenter -t "${host_pid[NAME]}" -n CMD
add_host() {
  local h=$1 n=$2
  unshare -n sleep 100000 &
  host_pid[$h]=$!
  HOST_PIDS+=($!)
  for _ in $(seq 50); do
    [ "$(readlink /proc/${host_pid[$h]}/ns/net)" != "$(readlink /proc/self/ns/net)" ] && break
    sleep 0.05
  done
  ip link add veth-$h type veth peer name eth0 netns "${host_pid[$h]}"
  ip link set veth-$h master br0
  ip link set veth-$h up
  nsenter -t "${host_pid[$h]}" -n sh -c "ip link set lo up && ip addr add 10.77.0.$n/24 dev eth0 &&
    ip link set eth0 up && ip route add 224.0.0.0/4 dev eth0"
}

# drop_udp PERCENT [HOST]: every UDP datagram arriving at this namespace (or HOST's) is dropped
# with that probability, independently per host.
drop_udp() {
  local p
  p=$(awk -v x="$1" 'BEGIN { printf "%.4f", x / 100 }')
  local run=()
  [ -n "${2:-}" ] && run=(nsenter -t "${host_pid[$2]}" -n)
  "${run[@]}" iptables -A INPUT -p udp -m statistic --mode random --probability "$p" -j DROP
}
