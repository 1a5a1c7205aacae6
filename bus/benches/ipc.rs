//! One-way latency of a predicted-trajectory message between two processes: the project's bus
//! (iceoryx2 shared memory) beside a Unix domain socket carrying the same bytes, in one run.
//!
//! `cargo bench -p bus --bench ipc` (add `-- --round-trips N` to change the sample count).
//!
//! Each sample is half a round trip: this process encodes a `Trajectory` and publishes it, the
//! peer (this binary again, started with `--peer`) receives, decodes, encodes the decoded
//! message and sends it back, and this process receives and decodes it. One direction is
//! therefore encode + publish + receive + decode. Transports:
//! - `bus, spin`: both sides poll `Subscriber::receive` in a loop (lowest latency, a core each;
//!   a poll that finds the trajectory bell's ring count unchanged does not ask iceoryx2);
//! - `bus, wake`: both sides block in `Bus::wait_for_message` (on the topics' bells, as the
//!   agents and the plant wait in the tick loop);
//! - `uds, block`: blocking `read` on a connected Unix stream socket (length-prefixed frames);
//! - `uds, spin`: the same socket non-blocking, polled in a loop.
//!
//! A `codec only` row times encode + decode alone in this process, the serialisation part of
//! each one-way figure. The last column is how many times faster than the spinning socket each
//! row is.
//!
//! Payloads: a broadcast of 14 states of 5 (a horizon of 10, its extension and the state) and one 10 times as
//! long (140 states). Shared memory lives under a prefix unique to this run, removed at the end.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use bus::{Bus, FleetSizing, Publisher, ServiceHandle, Shard, Subscriber, Topic};
use msgs::agent_to_agent::Trajectory;
use msgs::{RunId, VesselId};

const WARM_UP: usize = 500;
const DEFAULT_ROUND_TRIPS: usize = 10_000;
const STATE_DIM: u32 = 5;
const PAYLOADS: [(&str, usize); 2] = [
    ("trajectory of 14 states of 5", 14),
    ("10x longer (140 x 5)", 140),
];

#[derive(Debug, Clone, Copy, PartialEq)]
enum Transport {
    BusSpin,
    BusWake,
    UdsBlock,
    UdsSpin,
}

impl Transport {
    const ALL: [Transport; 4] = [Self::BusSpin, Self::BusWake, Self::UdsBlock, Self::UdsSpin];

    fn name(self) -> &'static str {
        match self {
            Self::BusSpin => "bus, spin",
            Self::BusWake => "bus, wake",
            Self::UdsBlock => "uds, block",
            Self::UdsSpin => "uds, spin",
        }
    }

    fn parse(text: &str) -> Option<Self> {
        Self::ALL
            .into_iter()
            .find(|t| t.name().replace(", ", "-") == text)
    }

    fn arg(self) -> String {
        self.name().replace(", ", "-")
    }

    /// Topics there and back: trajectory services (whose bells nobody sleeps on) or the
    /// tick-loop topics.
    fn topics(self) -> (Topic, Topic) {
        match self {
            Self::BusWake => (
                Topic::PlantTick,
                Topic::AgentToPlant(Shard::of(VesselId::FIRST)),
            ),
            _ => (
                Topic::Trajectory(VesselId::new(1).expect("id")),
                Topic::Trajectory(VesselId::new(2).expect("id")),
            ),
        }
    }
}

fn trajectory(states: usize) -> Trajectory {
    Trajectory {
        sender: VesselId::new(1).expect("id"),
        sent_tick: 7,
        published_ns: 0,
        state_dim: STATE_DIM,
        states: (0..states * STATE_DIM as usize)
            .map(|i| (i as f64 * 0.37).sin())
            .collect(),
    }
}

/// The two ends of one transport, as seen by one process. One exists at a time: its size does
/// not matter.
#[allow(clippy::large_enum_variant)]
enum Link {
    Bus {
        publisher: Publisher,
        subscriber: Subscriber,
        wake: bool,
        /// Dropped after the ports, before the node.
        _services: (ServiceHandle, ServiceHandle),
        bus: Bus,
    },
    Uds {
        stream: UnixStream,
        spin: bool,
        frame: Vec<u8>,
    },
}

impl Link {
    fn send(&mut self, message: &Trajectory) {
        match self {
            Link::Bus { publisher, .. } => publisher.send(message).expect("send"),
            Link::Uds { stream, frame, .. } => {
                frame.clear();
                frame.extend_from_slice(&[0; 4]);
                let mut body = Vec::new();
                msgs::encode_into(message, &mut body);
                frame[..4].copy_from_slice(&(body.len() as u32).to_le_bytes());
                frame.extend_from_slice(&body);
                stream.write_all(frame).expect("write");
            }
        }
    }

    fn receive(&mut self) -> Trajectory {
        match self {
            Link::Bus {
                bus,
                subscriber,
                wake,
                ..
            } => loop {
                if let Some(received) = subscriber.receive::<Trajectory>().expect("receive") {
                    return received.expect("decodes");
                }
                if *wake {
                    bus.wait_for_message(subscriber, Duration::from_millis(100))
                        .expect("wait");
                }
            },
            Link::Uds {
                stream,
                spin,
                frame,
            } => {
                let mut header = [0u8; 4];
                read_exact(stream, &mut header, *spin);
                frame.resize(u32::from_le_bytes(header) as usize, 0);
                read_exact(stream, frame, *spin);
                msgs::decode(frame).expect("decodes")
            }
        }
    }
}

fn read_exact(stream: &mut UnixStream, buffer: &mut [u8], spin: bool) {
    if !spin {
        return stream.read_exact(buffer).expect("read");
    }
    let mut filled = 0;
    while filled < buffer.len() {
        match stream.read(&mut buffer[filled..]) {
            Ok(0) => panic!("peer closed the socket"),
            Ok(n) => filled += n,
            Err(e) if e.kind() == ErrorKind::WouldBlock => std::hint::spin_loop(),
            Err(e) => panic!("read: {e}"),
        }
    }
}

fn bus_link(run: &RunId, transport: Transport, creator: bool) -> Link {
    let bus = Bus::new(run, if creator { "bench" } else { "peer" }).expect("bus");
    let (out, back) = transport.topics();
    let (send, receive) = if creator { (out, back) } else { (back, out) };
    let sizing = FleetSizing {
        vessels: 2,
        max_degree: 1,
    };
    let open = |topic: &Topic| {
        if creator {
            bus.create_service(topic, sizing).expect("create")
        } else {
            bus.open_service(topic, Duration::from_secs(10))
                .expect("open")
        }
    };
    let (send_service, receive_service) = (open(&send), open(&receive));
    let largest = msgs::encoded_len(&trajectory(PAYLOADS[1].1));
    let publisher = send_service.publisher(largest).expect("publisher");
    let subscriber = receive_service.subscriber().expect("subscriber");
    Link::Bus {
        publisher,
        subscriber,
        wake: transport == Transport::BusWake,
        _services: (send_service, receive_service),
        bus,
    }
}

fn uds_link(stream: UnixStream, transport: Transport) -> Link {
    let spin = transport == Transport::UdsSpin;
    stream.set_nonblocking(spin).expect("socket mode");
    Link::Uds {
        stream,
        spin,
        frame: Vec::new(),
    }
}

/// The peer: echo `count` messages.
fn peer(args: &[String]) {
    let transport = Transport::parse(&args[0]).expect("transport");
    let count: usize = args[2].parse().expect("count");
    let mut link = match transport {
        Transport::BusSpin | Transport::BusWake => {
            let run = RunId::new(args[1].clone()).expect("run id");
            let mut link = bus_link(&run, transport, false);
            // Say hello until the other side answers: its subscriber may not be connected yet.
            let hello = trajectory(1);
            loop {
                link.send(&hello);
                std::thread::sleep(Duration::from_millis(5));
                if let Link::Bus { subscriber, .. } = &link {
                    if subscriber
                        .receive::<Trajectory>()
                        .expect("receive")
                        .is_some()
                    {
                        break;
                    }
                }
            }
            link
        }
        _ => uds_link(UnixStream::connect(&args[3]).expect("connect"), transport),
    };
    for _ in 0..count {
        let message = link.receive();
        link.send(&message);
    }
}

struct Latencies {
    median_us: f64,
    p99_us: f64,
}

fn measure(link: &mut Link, message: &Trajectory, round_trips: usize) -> Latencies {
    let mut one_way_ns = Vec::with_capacity(round_trips);
    for i in 0..WARM_UP + round_trips {
        let started = Instant::now();
        link.send(message);
        let echo = link.receive();
        let elapsed = started.elapsed();
        assert_eq!(echo.states.len(), message.states.len());
        if i >= WARM_UP {
            one_way_ns.push(elapsed.as_nanos() as f64 / 2.0);
        }
    }
    one_way_ns.sort_by(f64::total_cmp);
    let at = |q: f64| one_way_ns[((one_way_ns.len() - 1) as f64 * q) as usize] / 1e3;
    Latencies {
        median_us: at(0.5),
        p99_us: at(0.99),
    }
}

/// Encode + decode of one message in this process, no transport: the codec's share of a
/// one-way figure. Timed over batches of 100 (a single pass is near the clock's resolution).
fn codec_only(message: &Trajectory, samples: usize) -> Latencies {
    const BATCH: u32 = 100;
    let mut buffer = Vec::new();
    let mut per_message_ns = Vec::with_capacity(samples);
    for i in 0..WARM_UP + samples {
        let started = Instant::now();
        for _ in 0..BATCH {
            msgs::encode_into(std::hint::black_box(message), &mut buffer);
            let decoded: Trajectory = msgs::decode(&buffer).expect("decodes");
            std::hint::black_box(decoded);
        }
        if i >= WARM_UP {
            per_message_ns.push((started.elapsed() / BATCH).as_nanos() as f64);
        }
    }
    per_message_ns.sort_by(f64::total_cmp);
    let at = |q: f64| per_message_ns[((per_message_ns.len() - 1) as f64 * q) as usize] / 1e3;
    Latencies {
        median_us: at(0.5),
        p99_us: at(0.99),
    }
}

fn spawn_peer(args: &[String]) -> Child {
    Command::new(std::env::current_exe().expect("own path"))
        .arg("--peer")
        .args(args)
        .spawn()
        .expect("peer starts")
}

fn run_one(transport: Transport, states: usize, round_trips: usize, scratch: &Path) -> Latencies {
    let count = (WARM_UP + round_trips).to_string();
    let message = trajectory(states);
    match transport {
        Transport::BusSpin | Transport::BusWake => {
            let run =
                RunId::new(format!("ipc-{}-{}", std::process::id(), transport.arg())).expect("id");
            let mut link = bus_link(&run, transport, true);
            let mut child = spawn_peer(&[transport.arg(), run.to_string(), count]);
            // Wait for the peer's hello, then answer it once so it starts echoing.
            let Link::Bus { subscriber, .. } = &link else {
                unreachable!()
            };
            while subscriber
                .receive::<Trajectory>()
                .expect("receive")
                .is_none()
            {
                std::thread::sleep(Duration::from_millis(1));
            }
            link.send(&trajectory(1));
            std::thread::sleep(Duration::from_millis(20));
            if let Link::Bus { subscriber, .. } = &link {
                while subscriber
                    .receive::<Trajectory>()
                    .expect("receive")
                    .is_some()
                {}
            }
            let result = measure(&mut link, &message, round_trips);
            assert!(child.wait().expect("peer exits").success());
            result
        }
        _ => {
            let path = scratch.join(format!("{}.sock", transport.arg()));
            let _ = std::fs::remove_file(&path);
            let listener = UnixListener::bind(&path).expect("bind");
            let mut child = spawn_peer(&[
                transport.arg(),
                "-".into(),
                count,
                path.display().to_string(),
            ]);
            let (stream, _) = listener.accept().expect("accept");
            let mut link = uds_link(stream, transport);
            let result = measure(&mut link, &message, round_trips);
            assert!(child.wait().expect("peer exits").success());
            let _ = std::fs::remove_file(&path);
            result
        }
    }
}

/// Removes what this run's prefix left: shared memory, iceoryx2's node counter, the config file.
fn clean_up(prefix: &str) {
    let _ = bus::cleanup_dead_nodes();
    let _ = std::fs::remove_file(std::env::temp_dir().join(format!("{prefix}iceoryx2.toml")));
    for root in ["/dev/shm", "/tmp/iceoryx2"] {
        remove_matching(Path::new(root), prefix);
    }
}

fn remove_matching(dir: &Path, prefix: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            remove_matching(&path, prefix);
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            let _ = std::fs::remove_file(path);
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("--peer") {
        return peer(&args[1..]);
    }
    let round_trips = args
        .iter()
        .position(|a| a == "--round-trips")
        .and_then(|i| args.get(i + 1)?.parse().ok())
        .unwrap_or(DEFAULT_ROUND_TRIPS);
    let prefix = format!("ipcbench{}_", std::process::id());
    // Single-threaded here, before any other thread exists; the peer inherits it.
    std::env::set_var(bus::PREFIX_ENV, &prefix);
    let scratch: PathBuf = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&scratch).expect("scratch folder");

    println!("one-way latency, {round_trips} round trips each (half a round trip per sample)\n");
    println!("| payload | bytes | transport | median [us] | p99 [us] | uds-spin median / median |");
    println!("|---|---:|---|---:|---:|---:|");
    for (label, states) in PAYLOADS {
        let bytes = msgs::encoded_len(&trajectory(states));
        let results: Vec<(Transport, Latencies)> = Transport::ALL
            .into_iter()
            .map(|t| (t, run_one(t, states, round_trips, &scratch)))
            .collect();
        // The reference is the spinning socket: a woken or blocking median on a virtual
        // machine is either a couple of microseconds or some thirty, from run to run, as the
        // sleeping side's CPU did or did not halt (HISTORY.md 2.4), for either transport.
        let uds = results
            .iter()
            .find(|(t, _)| *t == Transport::UdsSpin)
            .map(|(_, l)| l.median_us)
            .unwrap_or(f64::NAN);
        let codec = codec_only(&trajectory(states), round_trips);
        println!(
            "| {label} | {bytes} | codec only (encode + decode, no transport) | {:.2} | {:.2} | {:.2} |",
            codec.median_us,
            codec.p99_us,
            uds / codec.median_us
        );
        for (transport, latency) in &results {
            println!(
                "| {label} | {bytes} | {} | {:.2} | {:.2} | {:.2} |",
                transport.name(),
                latency.median_us,
                latency.p99_us,
                uds / latency.median_us
            );
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);
    clean_up(&prefix);
}
