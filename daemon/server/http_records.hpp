// The lab's records under /api/v1 (docs/http-api.md "Lab records"): devices under test and
// their histories, reference equipment (assets) and certificates, answered from the record
// store (calbench/store/record_store.hpp). For a request already authenticated (token, or
// session with its CSRF token) and routed here by api_request.
#pragma once

#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "calbench/store/record_store.hpp"
#include "http_messages.hpp"

namespace calbench::daemon {

// Whether /api/v1/<resource>/... is one of the records' resources (duts, assets, certificates).
bool is_records_resource(std::string_view resource);

// segments: the request's path split (split_path), starting "api", "v1", then the resource.
// store: the daemon's record store, null when it could not be opened (503 then). bench_id: this
// daemon's bench, the default bench of a run named in a certificate request. Errors are
// {"error", "status"} (and "errors": [{"source", "pointer", "reason"}] for a bad body): 400 bad
// input, 404 unknown, 405 wrong method, 409 a conflict (duplicate serial, a run that did not
// complete, an asset number registered already), 503 the store cannot be reached.
HttpResponse records_request(const std::shared_ptr<store::RecordStore>& store,
                             std::string_view bench_id, const HttpRequest& req,
                             const std::vector<std::string_view>& segments);

// "%20" and the like decoded; nullopt for a broken escape or a decoded control character.
std::optional<std::string> percent_decoded(std::string_view segment);

}  // namespace calbench::daemon
