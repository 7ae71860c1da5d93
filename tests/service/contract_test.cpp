// The contract: every route the server registers is in proto/openapi.yaml and every documented
// route exists; every problem type the server can emit is documented; proto's parameters and
// JSON forms behave.
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#include "flashmat/base/error.h"
#include "http/problem.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

// "METHOD /path" for each operation under `paths:` (two-space path keys, four-space methods).
std::set<std::string> documented_routes(const std::string& yaml) {
  std::set<std::string> out;
  std::istringstream in(yaml);
  std::string line, path;
  bool in_paths = false;
  std::regex path_re("^  (/[^ :]*):\\s*$"), method_re("^    (get|post|put|patch|delete):\\s*$");
  while (std::getline(in, line)) {
    if (line == "paths:") {
      in_paths = true;
      continue;
    }
    if (!line.empty() && line[0] != ' ' && line[0] != '#') in_paths = false;
    if (!in_paths) continue;
    std::smatch m;
    if (std::regex_match(line, m, path_re))
      path = m[1];
    else if (std::regex_match(line, m, method_re)) {
      std::string method = m[1];
      for (auto& ch : method) ch = static_cast<char>(std::toupper(ch));
      out.insert(method + " " + path);
    }
  }
  return out;
}

TEST(Contract, EveryRouteIsDocumentedAndEveryDocumentedRouteExists) {
  InProcessServer server;
  std::set<std::string> registered;
  for (const auto& r : server.service().routes()) registered.insert(r.method + " " + r.path);
  std::set<std::string> documented = documented_routes(proto::openapi_yaml());
  EXPECT_GE(documented.size(), 13u);
  EXPECT_EQ(registered, documented);
}

TEST(Contract, DocumentedRoutesAnswer) {
  // Not 404-for-no-route: each documented GET reaches a handler (404s there are problems
  // about the id, with a detail other than "no route").
  InProcessServer server;
  auto c = server.client();
  for (const auto& route : documented_routes(proto::openapi_yaml())) {
    if (route.rfind("GET ", 0) != 0) continue;
    std::string path = std::regex_replace(route.substr(4), std::regex("\\{id\\}"),
                                          "cap_aaaaaaaaaaaaaaaaaaaaaaaaaa");
    path = std::regex_replace(path, std::regex("\\{map\\}"), "normal");
    path = std::regex_replace(path, std::regex("\\{preview\\}"), "flash");
    auto r = c.Get(path.c_str());
    ASSERT_TRUE(r) << path;
    if (r->status == 404) {
      EXPECT_EQ(body_json(r)["detail"].get<std::string>().find("no route"), std::string::npos)
          << path;
    }
  }
}

TEST(Contract, OpenApiPassesRedoclyLint) {
  // Redocly's recommended rules (tools/openapi): errors fail; warnings (operations with no 4xx,
  // such as /healthz) are printed but allowed.
  const std::string redocly =
      std::string(FLASHMAT_SOURCE_DIR) + "/tools/openapi/node_modules/.bin/redocly";
  ASSERT_TRUE(fsys::exists(redocly)) << "tools/openapi has no node_modules: deploy/install-deps.sh runs npm ci there";
  TempDir dir;
  auto lint = run_process({"/usr/bin/node", redocly, "lint",
                           std::string(FLASHMAT_SOURCE_DIR) + "/proto/openapi.yaml", "--format=stylish"},
                          dir, {"REDOCLY_TELEMETRY=off", "REDOCLY_SUPPRESS_UPDATE_NOTICE=true"},
                          std::chrono::seconds(120));
  EXPECT_EQ(lint.code, 0) << lint.out << lint.err;
  EXPECT_EQ((lint.out + lint.err).find(" error "), std::string::npos) << lint.out << lint.err;
}

TEST(Contract, OpenApiPassesSwaggerCliValidate) {
  // A second, independent parser: swagger-cli resolves every $ref and checks the document
  // against the OpenAPI 3.1 schema.
  const std::string swagger =
      std::string(FLASHMAT_SOURCE_DIR) + "/tools/openapi/node_modules/.bin/swagger-cli";
  ASSERT_TRUE(fsys::exists(swagger)) << "tools/openapi has no swagger-cli: deploy/install-deps.sh runs npm ci there";
  TempDir dir;
  auto check = run_process({"/usr/bin/node", swagger, "validate",
                            std::string(FLASHMAT_SOURCE_DIR) + "/proto/openapi.yaml"},
                           dir, {}, std::chrono::seconds(120));
  EXPECT_EQ(check.code, 0) << check.out << check.err;
  EXPECT_NE(check.out.find("is valid"), std::string::npos) << check.out << check.err;
  // ...and it does refuse a description with a dangling reference.
  const std::string broken = dir / "broken.yaml";
  {
    std::ofstream out(broken);
    out << "openapi: 3.1.0\ninfo: {title: t, version: '1'}\npaths:\n  /x:\n    get:\n"
           "      responses:\n        '200': {$ref: '#/components/responses/Missing'}\n";
  }
  auto refused = run_process({"/usr/bin/node", swagger, "validate", broken}, dir, {},
                             std::chrono::seconds(120));
  EXPECT_NE(refused.code, 0) << refused.out << refused.err;
}

TEST(Contract, CaptureJsonIsOneDocument) {
  proto::CaptureResource c;
  c.id = "cap_x";
  c.state = proto::CaptureState::kDone;
  json j = proto::capture_json(c, std::array<double, 2>{-0.0034530565608, 0.00162775546778});
  EXPECT_EQ(j["id"], "cap_x");
  EXPECT_EQ(j["state"], "done");
  EXPECT_NE(j["maps"]["input.png"].get<std::string>().find("50 degree"), std::string::npos);
  EXPECT_EQ(j["height_range_plane_units"][0].get<double>(), -0.00345305656);  // 9 digits
  EXPECT_FALSE(proto::capture_json(c, std::nullopt).contains("height_range_plane_units"));
  // The range as height.png records it, and nothing from a PNG without one or a broken one.
  const std::string key = std::string("tEXtflashmat:height-range") + '\0';
  auto png_with = [&](const std::string& text) {
    const uint32_t n = uint32_t(key.size() - 4 + text.size());
    std::string chunk = {char(n >> 24), char(n >> 16), char(n >> 8), char(n)};
    return std::string("\x89PNG\r\n\x1a\n") + chunk + key + text + "CRC!";
  };
  auto range = proto::height_range_of_png(png_with("-0.5 0.25"));
  ASSERT_TRUE(range);
  EXPECT_EQ((*range)[0], -0.5);
  EXPECT_EQ((*range)[1], 0.25);
  EXPECT_FALSE(proto::height_range_of_png(png_with("-0.5")));
  EXPECT_FALSE(proto::height_range_of_png(png_with("-0.5 0.25 junk")));
  EXPECT_FALSE(proto::height_range_of_png("\x89PNG\r\n\x1a\n no chunk"));
  EXPECT_FALSE(proto::height_range_of_png(png_with("1 2").substr(0, 30)));  // cut short
}

TEST(Contract, EveryProblemTypeIsDocumented) {
  const std::string& yaml = proto::openapi_yaml();
  for (const auto& def : server::problem_defs()) {
    std::string entry = std::string(def.slug) + " " + std::to_string(def.status);
    EXPECT_NE(yaml.find(entry), std::string::npos) << entry;
  }
}

TEST(Contract, CoreErrorsMapToDocumentedStatuses) {
  using flashmat::ErrorCode;
  struct Case {
    ErrorCode code;
    int status;
    const char* slug;
  };
  for (const Case& k : {Case{ErrorCode::kEmptyInput, 400, "empty-input"},
                        Case{ErrorCode::kNotAnImage, 415, "not-an-image"},
                        Case{ErrorCode::kCorruptImage, 422, "corrupt-image"},
                        Case{ErrorCode::kImageTooLarge, 422, "image-too-large"},
                        Case{ErrorCode::kImageTooSmall, 422, "image-too-small"},
                        Case{ErrorCode::kUnsupported, 422, "unsupported"},
                        Case{ErrorCode::kIoError, 500, "internal"},
                        Case{ErrorCode::kBadWeights, 500, "internal"}}) {
    auto e = server::problem_for(Error(k.code, "/some/server/path broke"));
    EXPECT_EQ(e.status(), k.status) << k.slug;
    EXPECT_EQ(e.slug(), k.slug);
    if (k.status == 500) {
      EXPECT_EQ(e.detail().find("/some"), std::string::npos);
    }
  }
  auto p = server::problem_for(Error(ErrorCode::kInvalidArgument, "parameter 'fov_degrees' bad"));
  EXPECT_EQ(p.status(), 400);
  EXPECT_EQ(p.parameter(), "fov_degrees");
}

TEST(Contract, ParamsParseValidateAndRoundTrip) {
  auto p = proto::parse_capture_params(
      {{"fov_degrees", "62.5"}, {"linear", "true"}, {"resolution", "512"}});
  EXPECT_EQ(p.fov_degrees, 62.5);
  EXPECT_TRUE(p.linear);
  EXPECT_EQ(p.resolution, 512);
  EXPECT_EQ(proto::parse_capture_params(proto::capture_param_fields(p)), p);
  EXPECT_EQ(json(p).get<proto::CaptureParams>(), p);
  EXPECT_EQ(proto::canonical_params(proto::parse_capture_params({})),
            proto::canonical_params(proto::parse_capture_params({{"resolution", "256"}})));
  // Without symmetries the canonical form (hence every stored digest) is what it always was.
  EXPECT_EQ(proto::canonical_params(proto::parse_capture_params({})),
            R"({"focal_length_35mm":null,"fov_degrees":null,"linear":false,"resolution":256})");
  auto s = proto::parse_capture_params({{"symmetries", "4"}});
  EXPECT_EQ(s.symmetries, 4);
  EXPECT_FALSE(proto::parse_capture_params({}).symmetries.has_value());
  EXPECT_EQ(proto::parse_capture_params(proto::capture_param_fields(s)), s);
  EXPECT_EQ(json(s).get<proto::CaptureParams>(), s);
  EXPECT_NE(proto::canonical_params(s), proto::canonical_params(proto::parse_capture_params({})));
  for (const auto& bad :
       std::vector<std::pair<std::string, std::string>>{{"fov_degrees", ""},
                                                        {"fov_degrees", "nan"},
                                                        {"fov_degrees", "1e999"},
                                                        {"fov_degrees", "10x"},
                                                        {"resolution", "256.5"},
                                                        {"resolution", "2304"},
                                                        {"focal_length_35mm", "0"},
                                                        {"resolution", "-256"},
                                                        {"symmetries", "3"},
                                                        {"symmetries", "0"},
                                                        {"symmetries", "16"},
                                                        {"symmetries", "2.5"},
                                                        {"symmetries", "two"},
                                                        // decimal digits only (strtod reads hex)
                                                        {"resolution", "0x100"},
                                                        {"resolution", "0x1p8"},
                                                        {"resolution", "256.0"},
                                                        {"resolution", "+256"},
                                                        {"resolution", " 256"},
                                                        {"symmetries", "0x2"},
                                                        {"fov_degrees", "0x20"},
                                                        {"fov_degrees", "inf"},
                                                        {"fov_degrees", "1e"},
                                                        {"fov_degrees", "."},
                                                        {"x", "1"}})
    EXPECT_THROW(proto::parse_capture_params({bad}), Error) << bad.first << "=" << bad.second;
  EXPECT_THROW(proto::parse_capture_params({{"linear", "1"}, {"linear", "0"}}), Error);
  try {
    proto::parse_capture_params({{"resolution", "0x100"}});
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("decimal digits"), std::string::npos) << e.what();
  }
  // Plain decimal notation with a fraction or an exponent stays accepted where numbers are real.
  EXPECT_EQ(proto::parse_capture_params({{"fov_degrees", "6.25e1"}}).fov_degrees, 62.5);
  EXPECT_EQ(proto::parse_capture_params({{"fov_degrees", "45."}}).fov_degrees, 45.0);
}

TEST(Contract, RefineIsAnOptInRenderBudget) {
  auto r = proto::parse_capture_params({{"refine", "28"}});
  EXPECT_EQ(r.refine, 28);
  EXPECT_EQ(proto::parse_capture_params({}).refine, 0);
  EXPECT_EQ(proto::parse_capture_params(proto::capture_param_fields(r)), r);
  EXPECT_EQ(json(r).get<proto::CaptureParams>(), r);
  EXPECT_NE(proto::canonical_params(r), proto::canonical_params(proto::parse_capture_params({})));
  // Off, the canonical form (hence every stored digest) is what it was before the parameter.
  EXPECT_EQ(proto::canonical_params(proto::parse_capture_params({{"refine", "0"}})),
            proto::canonical_params(proto::parse_capture_params({})));
  EXPECT_EQ(proto::parse_capture_params({{"refine", "3"}}).refine, 3);
  EXPECT_EQ(proto::parse_capture_params({{"refine", "64"}}).refine, 64);
  for (const char* bad : {"1", "2", "65", "-1", "2.5", "many", "0x10"}) {
    try {
      proto::parse_capture_params({{"refine", bad}});
      ADD_FAILURE() << "refine=" << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("'refine'"), std::string::npos) << e.what();
    }
  }
  // The report survives JSON both ways; the hypothesis fields only when it was questioned.
  proto::RefinementReport report;
  report.budget = 28;
  report.exposure = {0.5, 1, 2};
  json j = report;
  EXPECT_FALSE(j.contains("finish_roughness"));
  EXPECT_FALSE(j.contains("network_score"));
  EXPECT_EQ(j["exposure"], json::array({0.5, 1, 2}));
  EXPECT_EQ(j.get<proto::RefinementReport>(), report);
  report.renders = 28;
  report.questioned = true;
  report.finish_roughness = 0.25;
  report.network_score = 0.125;
  report.dielectric_score = 0.5;
  j = report;
  EXPECT_EQ(j["dielectric_score"], 0.5);
  EXPECT_EQ(j.get<proto::RefinementReport>(), report);
  report.dielectric = true;
  EXPECT_EQ(json(report).get<proto::RefinementReport>(), report);
  proto::CaptureResource c;
  EXPECT_FALSE(json(c).contains("refinement"));
  c.refinement = report;
  EXPECT_EQ(json(c).get<proto::CaptureResource>().refinement, report);
}

TEST(Contract, TileableIsAnOptInParameter) {
  auto t = proto::parse_capture_params({{"tileable", "true"}});
  EXPECT_TRUE(t.tileable);
  EXPECT_FALSE(proto::parse_capture_params({}).tileable);
  EXPECT_EQ(proto::parse_capture_params(proto::capture_param_fields(t)), t);
  EXPECT_EQ(json(t).get<proto::CaptureParams>(), t);
  EXPECT_NE(proto::canonical_params(t), proto::canonical_params(proto::parse_capture_params({})));
  // Off, the canonical form (hence every stored digest) is what it was before the parameter.
  EXPECT_EQ(proto::canonical_params(proto::parse_capture_params({{"tileable", "false"}})),
            proto::canonical_params(proto::parse_capture_params({})));
  EXPECT_THROW(proto::parse_capture_params({{"tileable", "yes"}}), Error);
}

TEST(Contract, CaptureNamesAreLabelsOutsideTheDigest) {
  auto named = proto::parse_capture_params({{"name", "Oak board, \xc3\xa9tag\xc3\xa8re \xf0\x9f\xaa\xb5.jpg"}});
  ASSERT_TRUE(named.name.has_value());
  EXPECT_EQ(proto::parse_capture_params(proto::capture_param_fields(named)), named);
  EXPECT_EQ(json(named).get<proto::CaptureParams>(), named);
  // Another name, same photo and options: the same capture (the digest ignores the label).
  EXPECT_EQ(proto::canonical_params(named), proto::canonical_params(proto::parse_capture_params({})));
  EXPECT_NO_THROW(proto::parse_capture_params({{"name", std::string(200, 'a')}}));
  for (const std::string& bad : {std::string(), std::string(201, 'a'), std::string("tab\there"),
                                 std::string("nul\0x", 5), std::string("del\x7f"),
                                 std::string("\xc3"),              // truncated sequence
                                 std::string("\xc0\xaf"),          // overlong '/'
                                 std::string("\xed\xa0\x80"),      // a UTF-16 surrogate
                                 std::string("\xf4\x90\x80\x80"),  // past U+10FFFF
                                 std::string("\xc2\x85")}) {       // C1 control (NEL)
    EXPECT_THROW(proto::parse_capture_params({{"name", bad}}), Error) << json(bad.size()).dump();
    // What a client makes of such text is always a valid name (or none).
    auto made = proto::capture_name_from(bad);
    if (made) {
      EXPECT_NO_THROW(proto::parse_capture_params({{"name", *made}})) << *made;
    }
  }
  EXPECT_EQ(proto::capture_name_from("  tab\there.jpg "), "tab?here.jpg");
  EXPECT_EQ(proto::capture_name_from("\xff\xfeoak.png"), "??oak.png");
  EXPECT_FALSE(proto::capture_name_from("   ").has_value());
  // Cut at a character boundary: 100 two-byte characters fit, the 101st does not.
  std::string accents;
  for (int i = 0; i < 101; ++i) accents += "\xc3\xa9";
  EXPECT_EQ(proto::capture_name_from(accents)->size(), 200u);
}

TEST(Contract, ResourcesRoundTripThroughJson) {
  proto::CaptureResource c;
  c.id = "cap_abcdefghijklmnopqrstuvwxyz";
  c.state = proto::CaptureState::kFailed;
  c.timings = {{"total", 12.5}};
  c.error = proto::Problem{
      proto::problem_type("corrupt-image"), "Corrupt image", 422, "bad", "/x", "rid", std::nullopt};
  c.links = proto::capture_links(c.id, c.state);
  auto back = json(c).get<proto::CaptureResource>();
  EXPECT_EQ(back.id, c.id);
  EXPECT_EQ(back.state, c.state);
  EXPECT_EQ(back.timings, c.timings);
  ASSERT_TRUE(back.error);
  EXPECT_EQ(back.error->type, c.error->type);
  EXPECT_EQ(back.links, c.links);
  EXPECT_EQ(proto::capture_links(c.id, proto::CaptureState::kDone).count("normal"), 1u);
  EXPECT_TRUE(proto::valid_capture_id(c.id));
  EXPECT_FALSE(proto::valid_capture_id("cap_ABCDEFGHIJKLMNOPQRSTUVWXYZ"));
  EXPECT_FALSE(proto::valid_capture_id("../../etc/passwd"));
}

}  // namespace
}  // namespace flashmat::test
