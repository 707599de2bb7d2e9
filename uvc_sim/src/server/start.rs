//! Starting the simulator: the config with the command line's overrides, the shared world, and
//! each vehicle's listeners, receiver, truth and task.

use std::net::{Ipv4Addr, SocketAddr};
use std::path::PathBuf;

use tokio::net::TcpListener;
use tokio::sync::{mpsc, watch};

use super::connections::{accept_loop, pty_pair, serve_pty};
use super::truth::{open_truth, TruthSinks};
use super::vehicle_task::{run_vehicle, Pace};
use super::{
    bind_memory, check_pace, Endpoint, Listener, ServeOptions, ServerError, Task, ToVehicle,
    FIRST_MEMORY_CONNECTION,
};
use crate::config::{ConfigError, SimConfig, VehicleConfig};
use crate::uvc::SimVehicle;
use crate::world::{AnimalWorld, ReceiverSim};
use crate::world_serve::{self, SharedWorld, VehicleWorld, World};

/// `config` with the overrides of `options` (time scale, faults, truth files), checked.
pub(super) fn configured(
    config: SimConfig,
    options: &ServeOptions,
) -> Result<SimConfig, ServerError> {
    let mut config = config;
    if let Some(scale) = options.time_scale {
        config.time_scale = scale;
    }
    for v in &mut config.vehicle {
        v.faults.extend(options.faults.iter().cloned());
        if let Some(dir) = &options.truth_dir {
            v.truth_csv = Some(dir.join(format!("{}-truth.csv", v.name)));
        }
    }
    config.resolve_uvc()?;
    config.validate()?;
    check_pace(config.time_scale, config.step_s)?;
    Ok(config)
}

/// What every vehicle's start shares.
pub(super) struct Starting<'a> {
    pub options: &'a ServeOptions,
    pub world: &'a Option<World>,
    /// The in-memory listeners' prefix (none: not served in memory).
    pub memory_prefix: Option<&'a str>,
    pub shutdown: &'a watch::Sender<bool>,
    /// Told when a vehicle's task ends in an error.
    pub failed: &'a std::sync::Arc<tokio::sync::Notify>,
    pub pace: Pace,
}

impl Starting<'_> {
    /// Serves vehicle `i` (`vc`): its port, pty, in-memory listener and receiver, then its task.
    pub async fn serve_vehicle(
        &self,
        i: usize,
        vc: &VehicleConfig,
        tasks: &mut Vec<Task>,
    ) -> Result<Endpoint, ServerError> {
        let options = self.options;
        let shutdown = self.shutdown;
        let (listener, tcp) = bind_frontseat(i, vc, options.port).await?;
        let csv = match &vc.truth_csv {
            Some(path) => Some(open_truth(&vc.name, path)?),
            None => None,
        };
        let truth = TruthSinks {
            csv,
            tx: options.truth_tx.clone().map(|tx| (i, tx)),
        };
        let vehicle = SimVehicle::new(vc.clone())?;
        let (to_vehicle, from_conns) = mpsc::channel(256);
        let (link_tx, link_rx) = watch::channel(false);
        let (pty_path, memory) = self.serve_locally(vc, &to_vehicle, &link_rx, tasks)?;
        let served = start_receiver(
            vc,
            tcp.port(),
            memory.as_deref(),
            self.world,
            options,
            shutdown,
            tasks,
        )
        .await?;
        let endpoint = Endpoint {
            vehicle: vc.name.clone(),
            tcp,
            pty: pty_path,
            truth_csv: vc.truth_csv.clone(),
            memory,
            receiver: served.tcp,
            receiver_pty: served.pty,
            receiver_memory: served.memory,
        };
        tasks.push(tokio::spawn(accept_loop(
            Listener::Tcp(listener),
            1,
            to_vehicle,
            link_rx,
            shutdown.subscribe(),
        )));
        let vehicle_task = run_vehicle(
            vehicle,
            self.pace,
            truth,
            served.world,
            from_conns,
            link_tx,
            shutdown.subscribe(),
        );
        let told = self.failed.clone();
        tasks.push(tokio::spawn(async move {
            let result = vehicle_task.await;
            if result.is_err() {
                told.notify_one();
            }
            result
        }));
        Ok(endpoint)
    }

    /// Serves `vc` on a pty and an in-memory listener, when asked: the pty's path and the
    /// listener's name.
    fn serve_locally(
        &self,
        vc: &VehicleConfig,
        to_vehicle: &mpsc::Sender<ToVehicle>,
        link_rx: &watch::Receiver<bool>,
        tasks: &mut Vec<Task>,
    ) -> Result<(Option<PathBuf>, Option<String>), ServerError> {
        let shutdown = self.shutdown;
        let mut pty_path = None;
        if self.options.pty {
            let (master, slave, path) = pty_pair(vc.name.clone())?;
            pty_path = path;
            tasks.push(tokio::spawn(serve_pty(
                master,
                slave,
                to_vehicle.clone(),
                link_rx.clone(),
                shutdown.subscribe(),
            )));
        }
        let memory = self.memory_prefix.map(|p| format!("{p}/{}", vc.name));
        if let Some(name) = &memory {
            tasks.push(tokio::spawn(accept_loop(
                Listener::Memory(bind_memory(&vc.name, name)?),
                FIRST_MEMORY_CONNECTION,
                to_vehicle.clone(),
                link_rx.clone(),
                shutdown.subscribe(),
            )));
        }
        Ok((pty_path, memory))
    }
}

/// Vehicle `i`'s frontseat listener: the command line's port (plus `i`), the config's, or 5000
/// plus `i`.
async fn bind_frontseat(
    i: usize,
    vc: &VehicleConfig,
    port: Option<u16>,
) -> Result<(TcpListener, SocketAddr), ServerError> {
    let offset = u16::try_from(i).unwrap_or(u16::MAX);
    let port = match (port, vc.port) {
        (Some(0), _) => 0,
        (Some(p), _) => p.saturating_add(offset),
        (None, Some(p)) => p,
        (None, None) => 5000u16.saturating_add(offset),
    };
    let address = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    let listener = TcpListener::bind(address)
        .await
        .map_err(|source| ServerError::Bind {
            vehicle: vc.name.clone(),
            address,
            source,
        })?;
    let tcp = listener.local_addr().map_err(|source| ServerError::Bind {
        vehicle: vc.name.clone(),
        address,
        source,
    })?;
    Ok((listener, tcp))
}

/// The animals of `config`, shared by every vehicle task (none: no world).
pub(super) fn start_world(
    config: &SimConfig,
    options: &ServeOptions,
) -> Result<Option<World>, ServerError> {
    if config.animal.is_empty() {
        return Ok(None);
    }
    let animals = config
        .animal
        .iter()
        .enumerate()
        .map(|(index, a)| {
            crate::animal::Animal::new(a.clone())
                .map_err(|source| ServerError::Config(ConfigError::Animal { index, source }))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let world = AnimalWorld::new(animals, config.step_s);
    let dir = options.truth_dir.as_deref();
    SharedWorld::create(world, config.animal.len(), dir, options.animal_tx.clone()).map(Some)
}

/// A vehicle's view of the world and where its receiver is served (none: no receiver).
struct ServedReceiver {
    world: VehicleWorld,
    tcp: Option<SocketAddr>,
    pty: Option<PathBuf>,
    memory: Option<String>,
}

/// Vehicle `vc`'s receiver (when it has one and there is an animal): its port (and pty, and
/// in-memory listener `<frontseat_memory>/receiver`) served.
async fn start_receiver(
    vc: &VehicleConfig,
    frontseat_port: u16,
    frontseat_memory: Option<&str>,
    world: &Option<World>,
    options: &ServeOptions,
    shutdown: &watch::Sender<bool>,
    tasks: &mut Vec<Task>,
) -> Result<ServedReceiver, ServerError> {
    let mut served = ServedReceiver {
        world: VehicleWorld {
            world: world.clone(),
            receiver: None,
        },
        tcp: None,
        pty: None,
        memory: None,
    };
    let (Some(rc), Some(_)) = (&vc.receiver, world) else {
        return Ok(served);
    };
    // One tag: every vehicle hears the same pings, so the schedule's seed is the tag's.
    let sim = ReceiverSim::new(rc, u64::from(rc.tag)).map_err(ServerError::Task)?;
    let port = match (options.port, vc.receiver_port) {
        (Some(0), _) => 0,
        (_, Some(p)) => p,
        _ if frontseat_port == 0 => 0,
        _ => frontseat_port.saturating_add(1000),
    };
    let address = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    let bind_err = |source| ServerError::Bind {
        vehicle: format!("{} receiver", vc.name),
        address,
        source,
    };
    let listener = TcpListener::bind(address).await.map_err(bind_err)?;
    let tcp = listener.local_addr().map_err(bind_err)?;
    let lines = world_serve::line_channel();
    if options.pty {
        let (master, slave, path) = pty_pair(format!("{} receiver", vc.name))?;
        served.pty = path;
        tasks.push(tokio::spawn(world_serve::receiver_pty(
            master,
            slave,
            lines.subscribe(),
            shutdown.subscribe(),
        )));
    }
    if let Some(frontseat) = frontseat_memory {
        let name = format!("{frontseat}/receiver");
        let listener = bind_memory(&format!("{} receiver", vc.name), &name)?;
        tasks.push(tokio::spawn(world_serve::receiver_accept(
            Listener::Memory(listener),
            lines.clone(),
            shutdown.subscribe(),
        )));
        served.memory = Some(name);
    }
    tasks.push(tokio::spawn(world_serve::receiver_accept(
        Listener::Tcp(listener),
        lines.clone(),
        shutdown.subscribe(),
    )));
    served.world.receiver = Some((sim, lines));
    served.tcp = Some(tcp);
    Ok(served)
}
