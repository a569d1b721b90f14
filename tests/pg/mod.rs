//! A schema of the local PostgreSQL for one test (127.0.0.1:5432, database `test`, or
//! the URL in GRANFLOW_TEST_POSTGRES), dropped when the test ends. Without a server
//! the test is told to skip (on stderr), or fails where GRANFLOW_REQUIRE_POSTGRES is
//! set (CI). Every call runs on a thread of its own: the synchronous client may not
//! block an async test's thread.

pub struct Schema {
    admin: String,
    pub name: String,
}

impl Schema {
    /// A fresh schema named after the test and this process, or None.
    pub fn fresh(test: &str) -> Option<Schema> {
        let admin = std::env::var("GRANFLOW_TEST_POSTGRES")
            .unwrap_or_else(|_| "postgres://postgres@127.0.0.1:5432/test?connect_timeout=3".into());
        let name = format!("granflow_test_{}_{test}", std::process::id());
        let (a, n) = (admin.clone(), name.clone());
        let made = std::thread::spawn(move || {
            let mut c = postgres::Client::connect(&a, postgres::NoTls)?;
            c.batch_execute(&format!("DROP SCHEMA IF EXISTS {n} CASCADE; CREATE SCHEMA {n};"))
        })
        .join()
        .expect("the schema thread ends");
        match made {
            Ok(()) => Some(Schema { admin, name }),
            Err(e) => {
                // CI has PostgreSQL: there its absence is a failure, not a skip
                assert!(
                    std::env::var_os("GRANFLOW_REQUIRE_POSTGRES").is_none(),
                    "PostgreSQL not reachable ({admin}): {e}"
                );
                eprintln!("PostgreSQL not reachable ({admin}: {e}): `{test}` is skipped");
                None
            }
        }
    }

    /// The store URL of this schema (`--store`, `PostgresStore::open`).
    pub fn url(&self) -> String {
        let join = if self.admin.contains('?') { '&' } else { '?' };
        format!("{}{join}options=-c%20search_path%3D{}", self.admin, self.name)
    }
}

impl Drop for Schema {
    fn drop(&mut self) {
        let (admin, name) = (self.admin.clone(), self.name.clone());
        let _ = std::thread::spawn(move || {
            if let Ok(mut c) = postgres::Client::connect(&admin, postgres::NoTls) {
                let _ = c.batch_execute(&format!("DROP SCHEMA IF EXISTS {name} CASCADE"));
            }
        })
        .join();
    }
}
