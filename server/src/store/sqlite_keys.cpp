// API keys in the SQLite store: only the SHA-256 of each token is kept.
#include "store/sqlite_store.h"

namespace flashmat::server {

void SqliteStore::create_key(const std::string& name, const std::string& tenant,
                              const std::string& token_sha256) {
  auto c = pool_.acquire();
  Transaction tx(*c);
  {
    auto st = c->prepare("SELECT 1 FROM api_keys WHERE name = ?");
    st.bind(1, name);
    if (st.step()) throw DbError("a key named '" + name + "' already exists");
  }
  auto st = c->prepare(
      "INSERT INTO api_keys (name, tenant, token_sha256, created_ms) VALUES (?, ?, ?, ?)");
  st.bind(1, name).bind(2, tenant).bind(3, token_sha256).bind(4, now_ms());
  st.run();
  tx.commit();
}

bool SqliteStore::revoke_key(const std::string& name) {
  auto c = pool_.acquire();
  Transaction tx(*c);
  auto st = c->prepare("UPDATE api_keys SET revoked_ms = ? WHERE name = ? AND revoked_ms IS NULL");
  st.bind(1, now_ms()).bind(2, name);
  st.run();
  bool ok = c->changes() > 0;
  tx.commit();
  return ok;
}

std::vector<ApiKey> SqliteStore::list_keys() {
  auto c = pool_.acquire();
  auto st = c->prepare("SELECT name, tenant, created_ms, revoked_ms FROM api_keys ORDER BY name");
  std::vector<ApiKey> out;
  while (st.step()) out.push_back({st.text(0), st.text(1), st.int64(2), st.opt_int64(3)});
  return out;
}

bool SqliteStore::any_key_created() {
  auto c = pool_.acquire();
  auto st = c->prepare("SELECT EXISTS (SELECT 1 FROM api_keys)");
  return st.step() && st.int64(0) != 0;
}

std::optional<std::string> SqliteStore::tenant_for_token(const std::string& token_sha256) {
  auto c = pool_.acquire();
  auto st = c->prepare("SELECT tenant FROM api_keys WHERE token_sha256 = ? AND revoked_ms IS NULL");
  st.bind(1, token_sha256);
  if (!st.step()) return std::nullopt;
  return st.text(0);
}

}  // namespace flashmat::server
