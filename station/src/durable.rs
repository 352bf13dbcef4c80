//! The planner service's durable store (`serve --state DIR`): an embedded database (redb) that
//! keeps each mission's plan, with what it was planned from, every revision of it planned
//! after an abandoned sortie, and every state the service took in, in order. A restarted
//! `serve` given the same folder serves the same plan (and its last revision) instead of
//! planning again, and rebuilds its record and each vehicle's last state from the log before
//! it answers anyone; the agents' journals then fill in what it missed while it was down.
//!
//! Why redb: a single-file, crash-safe (copy-on-write B-trees, checksummed commits) embedded
//! key-value store in pure Rust, maintained, with no server and no C library, made for exactly
//! this; SQLite would bring a C build and SQL for what is two tables.

use agcvg_shared::Plan;
use redb::{Database, Durability, ReadableDatabase, ReadableTable, TableDefinition};
use std::path::{Path, PathBuf};
use std::sync::RwLock;

/// Mission id to (fingerprint, plan JSON).
const MISSIONS: TableDefinition<&str, (&str, &[u8])> = TableDefinition::new("missions");
/// Mission id to its instance (`Segment::epoch`, made when it was first planned).
const EPOCHS: TableDefinition<&str, u64> = TableDefinition::new("epochs");
/// (mission id, sequence) to a state's wire bytes.
const LOG: TableDefinition<(&str, u64), &[u8]> = TableDefinition::new("log");
/// (mission id, revision) to (the rendezvous whose sortie was abandoned, the revised plan's
/// JSON): each replanned revision served, so a restarted service serves the last one.
const REVISIONS: TableDefinition<(&str, u32), (u32, &[u8])> = TableDefinition::new("revisions");

/// Why the durable store failed.
#[derive(Clone, Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct DurableError {
    /// The database file.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

/// Whether redb refused a file for what is in it (cut short, corrupt, not a store, an old
/// format), rather than for who holds it or what the system allows.
fn damage(e: &redb::DatabaseError) -> bool {
    use redb::{DatabaseError as D, StorageError as S};
    match e {
        D::Storage(S::Corrupted(_)) | D::RepairAborted | D::UpgradeRequired(_) => true,
        D::Storage(S::Io(io)) => matches!(
            io.kind(),
            std::io::ErrorKind::UnexpectedEof | std::io::ErrorKind::InvalidData
        ),
        _ => false,
    }
}

/// What the store holds for a mission, against the fingerprint of the plan about to be served.
#[derive(Debug, PartialEq)]
pub enum Stored {
    /// Nothing: the mission is not under way.
    None,
    /// Its plan, planned from the same fingerprint, and its instance.
    Same(Plan, u64),
    /// A mission under way planned from another fingerprint (this one).
    Other(String),
}

/// The service's database.
pub struct Durable {
    /// The open database; `None` after a write failed (a full disk, an I/O error: redb then
    /// refuses every later operation until it is closed), opened again at the next write.
    db: RwLock<Option<Database>>,
    path: PathBuf,
}

impl std::fmt::Debug for Durable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Durable").field("path", &self.path).finish()
    }
}

impl Durable {
    /// Opens (or creates) the store in folder `dir` (file `agcvg.redb`). A store that cannot
    /// be opened (truncated, corrupt, not a store) is set aside, renamed
    /// `agcvg.redb.damaged-<ms since the Unix epoch>` and kept for inspection, and a new one is
    /// begun, with an error in the log: the missions are planned again and the agents' journals
    /// rebuild the record, where exiting would leave the agents without their router. When
    /// the new one cannot be made either (the folder is not writable), the first error is
    /// returned.
    pub fn open(dir: &Path) -> Result<Durable, DurableError> {
        let path = dir.join("agcvg.redb");
        let err = |message: String| DurableError {
            path: path.clone(),
            message,
        };
        std::fs::create_dir_all(dir).map_err(|e| err(format!("cannot create its folder: {e}")))?;
        let first = match Database::create(&path) {
            Ok(db) => return Self::with_tables(db, &path),
            Err(e) => {
                let damaged = damage(&e);
                let first = err(e.to_string());
                // Another `serve` holding it, a folder not readable: not damage, said as is.
                if !damaged || !path.is_file() {
                    return Err(first);
                }
                first
            }
        };
        let aside = dir.join(format!("agcvg.redb.damaged-{}", agcvg_shared::wall_ms()));
        std::fs::rename(&path, &aside).map_err(|_| first.clone())?;
        match Database::create(&path)
            .map_err(|e| err(e.to_string()))
            .and_then(|db| Self::with_tables(db, &path))
        {
            Ok(d) => {
                tracing::error!(path = %path.display(), aside = %aside.display(), why = %first.message, "durable store damaged: set aside, a new one begun (the missions are planned again; the agents' journals rebuild the record)");
                Ok(d)
            }
            Err(_) => Err(first),
        }
    }

    /// The store of database `db` at `path`, with its tables.
    fn with_tables(db: Database, path: &Path) -> Result<Durable, DurableError> {
        let d = Durable {
            db: RwLock::new(Some(db)),
            path: path.to_path_buf(),
        };
        // The tables exist from the start, so readers never meet a missing one.
        d.write(true, |tx| {
            tx.open_table(MISSIONS)?;
            tx.open_table(EPOCHS)?;
            tx.open_table(LOG)?;
            tx.open_table(REVISIONS)?;
            Ok(())
        })?;
        Ok(d)
    }

    /// The store's file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn err(&self, e: impl std::fmt::Display) -> DurableError {
        DurableError {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    /// Runs `f` in a write transaction and commits it (on disk when this returns with `sync`).
    /// A failed write closes the database (redb refuses every later operation after an I/O
    /// error until it is closed); the next write opens it again, so the store takes writes
    /// again once the disk has room.
    fn write(
        &self,
        sync: bool,
        f: impl FnOnce(&redb::WriteTransaction) -> Result<(), redb::Error>,
    ) -> Result<(), DurableError> {
        let mut g = self.db.write().expect("store lock");
        if g.is_none() {
            *g = Some(Database::create(&self.path).map_err(|e| {
                self.err(format!("cannot be opened again after a failed write: {e}"))
            })?);
            tracing::debug!(path = %self.path.display(), "durable store opened again after a failed write");
        }
        let db = g.as_ref().expect("opened above");
        let done = (|| {
            let mut tx = db.begin_write().map_err(|e| self.err(e))?;
            if !sync {
                tx.set_durability(Durability::None)
                    .map_err(|e| self.err(e))?;
            }
            f(&tx).map_err(|e| self.err(e))?;
            tx.commit().map_err(|e| self.err(e))
        })();
        if done.is_err() {
            *g = None;
        }
        done
    }

    /// Runs `f` on the database, opening it again first when a failed write closed it (a
    /// read needs no room on the disk: a full disk must not make what is stored unreadable).
    fn read<T>(
        &self,
        f: impl FnOnce(&Database) -> Result<T, DurableError>,
    ) -> Result<T, DurableError> {
        {
            let g = self.db.read().expect("store lock");
            if let Some(db) = g.as_ref() {
                return f(db);
            }
        }
        let mut g = self.db.write().expect("store lock");
        if g.is_none() {
            *g = Some(Database::create(&self.path).map_err(|e| {
                self.err(format!(
                    "closed after a failed write, and cannot be opened again: {e}"
                ))
            })?);
        }
        f(g.as_ref().expect("opened above"))
    }

    /// What the store holds for `mission` against `fingerprint` (what a plan depends on: the
    /// scenario's text, the method, the reserve): its plan and instance when it was planned
    /// from that, or the fingerprint it was planned from otherwise (a mission under way: a
    /// completed one is forgotten). A store written before instances were kept gives instance 0.
    pub fn plan(&self, mission: &str, fingerprint: &str) -> Result<Stored, DurableError> {
        self.read(|db| {
            let tx = db.begin_read().map_err(|e| self.err(e))?;
            let t = tx.open_table(MISSIONS).map_err(|e| self.err(e))?;
            let Some(v) = t.get(mission).map_err(|e| self.err(e))? else {
                return Ok(Stored::None);
            };
            let (fp, json) = v.value();
            if fp != fingerprint {
                return Ok(Stored::Other(fp.to_string()));
            }
            let plan = serde_json::from_slice(json).map_err(|e| {
                self.err(format!("the stored plan of `{mission}` does not read: {e}"))
            })?;
            let epochs = tx.open_table(EPOCHS).map_err(|e| self.err(e))?;
            let epoch = epochs
                .get(mission)
                .map_err(|e| self.err(e))?
                .map_or(0, |e| e.value());
            Ok(Stored::Same(plan, epoch))
        })
    }

    /// Stores `mission`'s plan, what it was planned from and its instance; a new plan starts a
    /// new log (and has no revisions).
    pub fn put_plan(
        &self,
        mission: &str,
        fingerprint: &str,
        plan: &Plan,
        epoch: u64,
    ) -> Result<(), DurableError> {
        let json = serde_json::to_vec(plan).expect("plans serialise");
        self.write(true, |tx| {
            tx.open_table(MISSIONS)?
                .insert(mission, (fingerprint, json.as_slice()))?;
            tx.open_table(EPOCHS)?.insert(mission, epoch)?;
            let mut log = tx.open_table(LOG)?;
            log.retain_in((mission, 0)..=(mission, u64::MAX), |_, _| false)?;
            tx.open_table(REVISIONS)?
                .retain_in((mission, 0)..=(mission, u32::MAX), |_, _| false)?;
            Ok(())
        })
    }

    /// Stores revision `revision` of `mission`: `plan`, planned again after the sortie of
    /// rendezvous `index` was abandoned. On disk when this returns.
    pub fn put_revision(
        &self,
        mission: &str,
        revision: u32,
        index: u32,
        plan: &Plan,
    ) -> Result<(), DurableError> {
        let json = serde_json::to_vec(plan).expect("plans serialise");
        self.write(true, |tx| {
            tx.open_table(REVISIONS)?
                .insert((mission, revision), (index, json.as_slice()))?;
            Ok(())
        })
    }

    /// `mission`'s stored revisions, in order: (revision, abandoned rendezvous, plan).
    pub fn revisions(&self, mission: &str) -> Result<Vec<(u32, u32, Plan)>, DurableError> {
        self.read(|db| {
            let tx = db.begin_read().map_err(|e| self.err(e))?;
            let t = tx.open_table(REVISIONS).map_err(|e| self.err(e))?;
            let mut out = Vec::new();
            for r in t
                .range((mission, 0)..=(mission, u32::MAX))
                .map_err(|e| self.err(e))?
            {
                let (k, v) = r.map_err(|e| self.err(e))?;
                let (revision, (index, json)) = (k.value().1, v.value());
                let plan = serde_json::from_slice(json).map_err(|e| {
                    self.err(format!(
                        "revision {revision} of `{mission}` does not read: {e}"
                    ))
                })?;
                out.push((revision, index, plan));
            }
            Ok(out)
        })
    }

    /// Appends a state (its wire bytes) to `mission`'s log; with `sync`, on disk when this
    /// returns (else with the next synced commit).
    pub fn log(
        &self,
        mission: &str,
        seq: u64,
        bytes: &[u8],
        sync: bool,
    ) -> Result<(), DurableError> {
        self.write(sync, |tx| {
            tx.open_table(LOG)?.insert((mission, seq), bytes)?;
            Ok(())
        })
    }

    /// Appends states held back while the store could not be written (each a mission, its
    /// sequence number and wire bytes) in one transaction, on disk when this returns: all or
    /// none.
    pub fn log_all(&self, states: &[(&str, u64, &[u8])]) -> Result<(), DurableError> {
        self.write(true, |tx| {
            let mut log = tx.open_table(LOG)?;
            for &(mission, seq, bytes) in states {
                log.insert((mission, seq), bytes)?;
            }
            Ok(())
        })
    }

    /// Forgets `mission` (it completed): its plan, its revisions and its log.
    pub fn forget(&self, mission: &str) -> Result<(), DurableError> {
        self.write(true, |tx| {
            tx.open_table(MISSIONS)?.remove(mission)?;
            tx.open_table(LOG)?
                .retain_in((mission, 0)..=(mission, u64::MAX), |_, _| false)?;
            tx.open_table(REVISIONS)?
                .retain_in((mission, 0)..=(mission, u32::MAX), |_, _| false)?;
            Ok(())
        })
    }

    /// `mission`'s logged states, in order.
    pub fn replay(&self, mission: &str) -> Result<Vec<Vec<u8>>, DurableError> {
        self.read(|db| {
            let tx = db.begin_read().map_err(|e| self.err(e))?;
            let t = tx.open_table(LOG).map_err(|e| self.err(e))?;
            let mut out = Vec::new();
            for r in t
                .range((mission, 0)..=(mission, u64::MAX))
                .map_err(|e| self.err(e))?
            {
                let (_, v) = r.map_err(|e| self.err(e))?;
                out.push(v.value().to_vec());
            }
            Ok(out)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_revisions_and_logs_survive_reopening() {
        let dir = std::env::temp_dir().join(format!("agcvg-durable-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/field-trial-small/scenario.toml");
        let (_, plan) = crate::plan_mission(
            &path,
            None,
            agcvg_planner::Method::Agcvg,
            &agcvg_planner::PlanOptions::default(),
        )
        .unwrap();
        {
            let d = Durable::open(&dir).unwrap();
            assert_eq!(d.plan("m", "fp").unwrap(), Stored::None);
            d.put_plan("m", "fp", &plan, 42).unwrap();
            d.log("m", 0, b"one", false).unwrap();
            d.log("m", 1, b"two", true).unwrap();
            d.log("other", 0, b"x", true).unwrap();
            d.put_revision("m", 1, 3, &plan).unwrap();
        }
        let d = Durable::open(&dir).unwrap();
        // The plan comes back with its mission instance: a restarted service serves the same one.
        assert_eq!(d.plan("m", "fp").unwrap(), Stored::Same(plan.clone(), 42));
        assert_eq!(
            d.plan("m", "another scenario").unwrap(),
            Stored::Other("fp".into())
        );
        assert_eq!(
            d.replay("m").unwrap(),
            vec![b"one".to_vec(), b"two".to_vec()]
        );
        assert_eq!(d.revisions("m").unwrap(), vec![(1, 3, plan.clone())]);
        assert!(d.revisions("other").unwrap().is_empty());
        // Planning again starts a new log, with no revisions.
        d.put_plan("m", "fp2", &plan, 43).unwrap();
        assert!(d.replay("m").unwrap().is_empty());
        assert!(d.revisions("m").unwrap().is_empty());
        assert_eq!(d.replay("other").unwrap().len(), 1);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A store cut short, or junk where the store was: set aside whole under a new name, and
    /// a new empty store opens in its place. One held by another `serve` is not touched.
    #[test]
    fn a_damaged_store_is_set_aside_and_a_new_one_begun() {
        for (name, damage) in [
            ("cut", None),
            ("junk", Some(b"not a database at all".to_vec())),
        ] {
            let dir =
                std::env::temp_dir().join(format!("agcvg-durable-{name}-{}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            {
                let d = Durable::open(&dir).unwrap();
                d.log("m", 0, b"one", true).unwrap();
            }
            let file = dir.join("agcvg.redb");
            let bytes = std::fs::read(&file).unwrap();
            let broken = damage.unwrap_or_else(|| bytes[..bytes.len() / 2].to_vec());
            std::fs::write(&file, &broken).unwrap();
            let d = Durable::open(&dir).unwrap();
            assert!(d.replay("m").unwrap().is_empty(), "{name}: a new store");
            let aside: Vec<_> = std::fs::read_dir(&dir)
                .unwrap()
                .map(|e| e.unwrap().path())
                .filter(|p| p.to_string_lossy().contains("agcvg.redb.damaged-"))
                .collect();
            assert_eq!(aside.len(), 1, "{name}: {aside:?}");
            assert_eq!(
                std::fs::read(&aside[0]).unwrap(),
                broken,
                "{name}: kept as it was"
            );
            // The store open here: a second open is refused, and nothing is set aside.
            let again = Durable::open(&dir);
            assert!(again.is_err(), "{name}: opened twice");
            let count = std::fs::read_dir(&dir).unwrap().count();
            assert_eq!(count, 2, "{name}: nothing more set aside");
            drop(d);
            std::fs::remove_dir_all(&dir).ok();
        }
    }
}
