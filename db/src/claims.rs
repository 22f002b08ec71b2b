//! Job claims (migration 0008): how workers on several machines share the queued training
//! runs and evaluations through the store alone. A claim is a worker's name and a lease
//! expiry on the row; on PostgreSQL the claiming query locks the row it picks with
//! `FOR UPDATE SKIP LOCKED`, so two workers never pick the same one and neither waits for
//! the other. A claim whose lease has expired is free again: its worker stopped renewing it.

use std::time::Duration;

use crate::{now_text, Db, DbResult, Engine};

/// Which claimable kind of job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum JobTable {
    Run,
    Evaluation,
}

/// The claiming statement of a table, with the row lock PostgreSQL takes (`$lock`; SQLite
/// has one writer at a time and no such clause); `@SKIP@` is where skipped ids go.
macro_rules! claim_sql {
    ($table:literal, $lock:literal) => {
        concat!(
            "UPDATE ",
            $table,
            " SET claimed_by = $1, lease_expires_at = $2 WHERE id = \
             (SELECT id FROM ",
            $table,
            " WHERE status IN ('queued', 'running') \
               AND (claimed_by IS NULL OR lease_expires_at < $3) @SKIP@ ORDER BY id LIMIT 1",
            $lock,
            ") RETURNING id"
        )
    };
}

/// A lease expiry `lease` from now, as the stored text.
fn lease_until(lease: Duration) -> String {
    let t = time::OffsetDateTime::now_utc() + lease;
    crate::timestamp_text(t)
}

/// What a worker learns when it renews its claims.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Renewal {
    /// Jobs still held, their leases renewed.
    pub held: Vec<i64>,
    /// Runs cancelled meanwhile (their claim is still this worker's): stop them.
    pub cancelled: Vec<i64>,
}

impl Db {
    /// Claims the oldest queued (or orphaned: running with an expired claim, or none) job of
    /// `table` for `worker`, for `lease`, other than those in `skip` (jobs this worker found
    /// it cannot run); its id.
    pub async fn claim_job(
        &self,
        table: JobTable,
        worker: &str,
        lease: Duration,
        skip: &[i64],
    ) -> DbResult<Option<i64>> {
        let sql = match (table, self.engine) {
            (JobTable::Run, Engine::Sqlite) => claim_sql!("runs", ""),
            (JobTable::Run, Engine::Postgres) => claim_sql!("runs", " FOR UPDATE SKIP LOCKED"),
            (JobTable::Evaluation, Engine::Sqlite) => claim_sql!("evaluations", ""),
            (JobTable::Evaluation, Engine::Postgres) => {
                claim_sql!("evaluations", " FOR UPDATE SKIP LOCKED")
            }
        };
        // The skipped ids are this crate's own integers, written into the text (the `Any`
        // driver binds no arrays).
        let skip: String = skip.iter().map(|id| format!(" AND id <> {id}")).collect();
        let sql = sql.replace("@SKIP@", &skip);
        Ok(sqlx::query_scalar(sqlx::AssertSqlSafe(sql))
            .bind(worker)
            .bind(lease_until(lease))
            .bind(now_text())
            .fetch_optional(&self.pool)
            .await?)
    }

    /// Renews `worker`'s leases on `ids` of `table` for `lease`: those it still holds, and
    /// the runs among them cancelled meanwhile. A job missing from both was taken by another
    /// worker (this one's lease expired) or deleted: the worker must stop it without
    /// writing anything more.
    pub async fn renew_claims(
        &self,
        table: JobTable,
        worker: &str,
        ids: &[i64],
        lease: Duration,
    ) -> DbResult<Renewal> {
        let (renew, status) = match table {
            JobTable::Run => (
                "UPDATE runs SET lease_expires_at = $3 WHERE id = $1 AND claimed_by = $2",
                "SELECT status FROM runs WHERE id = $1",
            ),
            JobTable::Evaluation => (
                "UPDATE evaluations SET lease_expires_at = $3 WHERE id = $1 AND claimed_by = $2",
                "SELECT status FROM evaluations WHERE id = $1",
            ),
        };
        let until = lease_until(lease);
        let mut renewal = Renewal::default();
        for &id in ids {
            let held = sqlx::query(renew)
                .bind(id)
                .bind(worker)
                .bind(&until)
                .execute(&self.pool)
                .await?
                .rows_affected()
                == 1;
            if !held {
                continue;
            }
            let status: Option<String> =
                sqlx::query_scalar(status).bind(id).fetch_optional(&self.pool).await?;
            match status.as_deref() {
                Some("cancelled") => renewal.cancelled.push(id),
                Some(_) => renewal.held.push(id),
                None => {}
            }
        }
        Ok(renewal)
    }

    /// Clears `worker`'s claim on a job (done, or given back); false if it held none.
    pub async fn release_claim(&self, table: JobTable, worker: &str, id: i64) -> DbResult<bool> {
        let sql = match table {
            JobTable::Run => {
                "UPDATE runs SET claimed_by = NULL, lease_expires_at = NULL \
                 WHERE id = $1 AND claimed_by = $2"
            }
            JobTable::Evaluation => {
                "UPDATE evaluations SET claimed_by = NULL, lease_expires_at = NULL \
                 WHERE id = $1 AND claimed_by = $2"
            }
        };
        let r = sqlx::query(sql).bind(id).bind(worker).execute(&self.pool).await?;
        Ok(r.rows_affected() == 1)
    }

    /// Who holds a job's claim, if anyone (for tests and the dashboard).
    pub async fn claim_holder(&self, table: JobTable, id: i64) -> DbResult<Option<String>> {
        let sql = match table {
            JobTable::Run => "SELECT claimed_by FROM runs WHERE id = $1",
            JobTable::Evaluation => "SELECT claimed_by FROM evaluations WHERE id = $1",
        };
        let holder: Option<Option<String>> =
            sqlx::query_scalar(sql).bind(id).fetch_optional(&self.pool).await?;
        Ok(holder.flatten())
    }
}
